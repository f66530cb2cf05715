//! CDR throughput of a 1920x1080 rgb8 Image against a plain memcpy of the same bytes, measured
//! in one run: `cargo bench -p smoke_seg_msgs --bench cdr`.

// Tests, benchmarks and examples stop at the first failure they meet: unwrap/expect is their
// assertion (the workspace denies both in library and binary code).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use smoke_seg_msgs::builtin_interfaces::Time;
use smoke_seg_msgs::sensor_msgs::Image;
use smoke_seg_msgs::std_msgs::Header;

fn full_hd_rgb8() -> Image {
    let (w, h) = (1920u32, 1080u32);
    Image {
        header: Header { stamp: Time { sec: 1532815326, nanosec: 0 }, frame_id: "camera_optical_frame".into() },
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: w * 3,
        data: (0..(w * h * 3) as usize).map(|i| (i * 31 % 251) as u8).collect(),
    }
}

fn bench(c: &mut Criterion) {
    let image = full_hd_rgb8();
    let encoded = smoke_seg_msgs::encode(&image).expect("encode");
    let mut group = c.benchmark_group("image_1920x1080_rgb8");
    group.throughput(Throughput::Bytes(image.data.len() as u64));
    group.bench_function("memcpy", |b| b.iter(|| black_box(black_box(&image.data).to_vec())));
    group.bench_function("serialize", |b| b.iter(|| smoke_seg_msgs::encode(black_box(&image)).expect("encode")));
    group.bench_function("deserialize", |b| {
        b.iter(|| smoke_seg_msgs::decode::<Image>(black_box(&encoded)).expect("decode"))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
