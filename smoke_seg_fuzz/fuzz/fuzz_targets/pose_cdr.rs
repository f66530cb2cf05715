#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| smoke_seg_fuzz::pose_cdr(data));
