#![no_main]
//! libFuzzer target: `cargo fuzz run compile --features libfuzzer corpus`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| ehac_fuzz::run(data));
