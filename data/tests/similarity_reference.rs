//! The DTW distance against dtaidistance's, on series and distances that
//! `tests/fixtures/make_dtw_reference.py` wrote (committed, so no Python is needed here).

use aurl_data::similarity::dtw;

#[test]
fn dtw_equals_dtaidistance() {
    let text = include_str!("fixtures/dtw_reference.json");
    let fixture: serde_json::Value = serde_json::from_str(text).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert!(cases.len() >= 12);
    let series = |v: &serde_json::Value| -> Vec<f32> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect()
    };
    for case in cases {
        let (a, b) = (series(&case["a"]), series(&case["b"]));
        let expected = case["distance"].as_f64().unwrap();
        let got = dtw(&a, &b);
        assert!(
            (got - expected).abs() <= 1e-9 * expected.max(1.0),
            "{} x {}: {got} vs dtaidistance {expected}",
            a.len(),
            b.len()
        );
    }
}
