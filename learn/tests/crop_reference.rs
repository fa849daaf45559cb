//! BYOL's resized crop against torchvision's `resized_crop` (bilinear, no antialiasing) for
//! fixed boxes, downsampling to the reference code's (4, 14) and upsampling back to the input's
//! size. The references come from `tests/fixtures/make_crop_reference.py` (committed, so no
//! Python is needed here).

use aurl_learn::train::crop::{CropBox, resize_box};
use safetensors::SafeTensors;

mod reference;
use reference::floats as values;

const FIXTURE: &[u8] = include_bytes!("fixtures/crop_reference.safetensors");

#[test]
fn the_interpolation_equals_torchvision_s_for_fixed_boxes() {
    let st = SafeTensors::deserialize(FIXTURE).unwrap();
    let (_, header) = SafeTensors::read_metadata(FIXTURE).unwrap();
    let metadata = header.metadata().clone().unwrap();
    let (shape, input) = values(&st, "input");
    let shape: [usize; 3] = shape.try_into().unwrap();
    let mut cases = 0;
    for k in 0.. {
        let Some(spec) = metadata.get(&format!("case{k}")) else {
            break;
        };
        let v: Vec<usize> = spec.split(',').map(|x| x.parse().unwrap()).collect();
        let crop = CropBox {
            top: v[0],
            left: v[1],
            height: v[2],
            width: v[3],
        };
        let (out_shape, want) = values(&st, &format!("case{k}"));
        assert_eq!(out_shape, [shape[0], v[4], v[5]], "case {k}");
        let got = resize_box(&input, shape, crop, [v[4], v[5]]);
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        // The same arithmetic in f32: a few units in the last place of values up to about 4.
        assert!(worst < 2e-6, "case {k} ({spec}): {worst}");
        cases += 1;
    }
    assert_eq!(cases, 12);
}
