#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| s3m_fuzz::weight_file(data));
