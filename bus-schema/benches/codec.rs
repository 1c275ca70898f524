//! Encode and decode cost of one pose frame (`cargo bench -p bus-schema --bench codec`).

use bus_schema::message::{Message, PoseMsg, PreviousPose, Stamp};
use bus_schema::{decode, encode};
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

fn pose() -> Message {
    Message::Pose(PoseMsg {
        robot_id: 17,
        stamp: Stamp::Round(12_345),
        position: [0.25, 0.75],
        velocity: [-0.02, 0.13],
        timestamp_ns: 1_797_177_721_374_971_344,
        previous: Some(PreviousPose {
            position: [0.251, 0.749],
            velocity: [-0.021, 0.129],
            timestamp_ns: 1_797_177_721_174_971_344,
        }),
    })
}

fn codec(c: &mut Criterion) {
    let m = pose();
    let f = encode(&m);
    c.bench_function("encode_pose", |b| b.iter(|| encode(black_box(&m))));
    c.bench_function("decode_pose", |b| b.iter(|| decode(black_box(&f))));
}

criterion_group!(benches, codec);
criterion_main!(benches);
