//! The `params.pt` reader on arbitrary bytes: an error or a tensor, never a panic, an abort or
//! an allocation beyond its bounds. Seed it with the fixtures:
//! `cargo +nightly fuzz run params_pt ../data/tests/fixtures/aurl ../data/tests/fixtures/hostile`
//! reads every file under them as a starting input.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = aurl_learn::torchfile::parse(data) {
        assert_eq!(t.values.len(), t.shape.iter().product::<usize>());
    }
});
