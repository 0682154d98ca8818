//! Tests of [`super`] (`src/algos/replay.rs`).

use super::*;
use crate::nn;

#[test]
fn replay_buffer_stores_wraps_and_samples() {
    let mut buf = ReplayBuffer::new(2, 1, 3);
    assert!(buf.is_empty());
    assert!(buf.sample_batch(4, &mut nn::seeded_rng(0)).is_err());
    for i in 0..5 {
        let x = i as f32;
        buf.store(
            &[x, -x],
            &[10.0 + x],
            100.0 + x,
            &[x + 0.5, -x - 0.5],
            i == 4,
        );
    }
    // Capacity 3: transitions 2, 3, 4 are kept, the 4th and 5th overwrote the oldest.
    assert_eq!(buf.len(), 3);
    assert_eq!(buf.rew_buf, vec![103.0, 104.0, 102.0]);
    assert_eq!(buf.done_buf, vec![0.0, 1.0, 0.0]);
    assert_eq!(buf.obs_buf, vec![3.0, -3.0, 4.0, -4.0, 2.0, -2.0]);

    let batch = buf.sample_batch(64, &mut nn::seeded_rng(1)).unwrap();
    assert_eq!(batch.obs.dims(), &[64, 2]);
    assert_eq!(batch.obs2.dims(), &[64, 2]);
    assert_eq!(batch.act.dims(), &[64, 1]);
    assert_eq!(batch.rew.dims(), &[64]);
    assert_eq!(batch.done.dims(), &[64]);
    // Every row is one stored transition, its parts kept together.
    let (o, o2, a) = (
        batch.obs.to_vec2::<f32>().unwrap(),
        batch.obs2.to_vec2::<f32>().unwrap(),
        batch.act.to_vec2::<f32>().unwrap(),
    );
    let (r, d) = (
        batch.rew.to_vec1::<f32>().unwrap(),
        batch.done.to_vec1::<f32>().unwrap(),
    );
    let mut seen = std::collections::HashSet::new();
    for k in 0..64 {
        let x = o[k][0];
        assert!([2.0, 3.0, 4.0].contains(&x), "{x}");
        assert_eq!(o[k][1], -x);
        assert_eq!(o2[k], vec![x + 0.5, -x - 0.5]);
        assert_eq!(a[k][0], 10.0 + x);
        assert_eq!(r[k], 100.0 + x);
        assert_eq!(d[k], if x == 4.0 { 1.0 } else { 0.0 });
        seen.insert(x as i32);
    }
    assert_eq!(seen.len(), 3, "uniform sampling reaches every transition");
}

#[test]
fn replay_buffer_wraps_around() {
    let mut buf = ReplayBuffer::new(1, 2, 2);
    for i in 0..3 {
        let x = i as f32;
        buf.store(&[x], &[x, -x], x, &[x + 1.0], false);
    }
    assert_eq!(buf.len(), 2);
    assert_eq!(buf.obs_buf, vec![2.0, 1.0]);
    assert_eq!(buf.act_buf, vec![2.0, -2.0, 1.0, -1.0]);
    let b = buf.sample_batch(5, &mut nn::seeded_rng(0)).unwrap();
    assert_eq!(
        (b.obs.dims(), b.act.dims(), b.rew.dims()),
        (&[5, 1][..], &[5, 2][..], &[5][..])
    );
    let (o, a) = (
        b.obs.to_vec2::<f32>().unwrap(),
        b.act.to_vec2::<f32>().unwrap(),
    );
    for k in 0..5 {
        assert_eq!(a[k], vec![o[k][0], -o[k][0]]);
    }
}
