//! The readers of a dataset directory's JSON files on arbitrary bytes: the metadata, a
//! manifest and a split parse or are refused, and a parsed metadata is safe to plan from.

#![no_main]

use aurl_learn::dataset::{Metadata, Split, episode_ids, parse_manifest};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = serde_json::from_slice::<Metadata>(data) {
        assert!(m.check().is_ok());
        let _ = episode_ids(&m).take(1000).count();
        let _ = m.wav_bytes();
        if let Ok(s) = serde_json::from_slice::<Split>(data) {
            let _ = s.check(&m);
        }
    }
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse_manifest(text);
    }
});
