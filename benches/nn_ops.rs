//! Micro-benchmarks of the NN toolkit's hot paths (run: `cargo bench --bench nn_ops`).
//! Figures are printed as times and as ratios measured in the same run.

use std::time::Instant;

use candle_core::{Device, Tensor};
use spinup::env::Space;
use spinup::nn::{act, seeded_rng, Activation, MlpActorCritic};

fn time<F: FnMut()>(reps: usize, mut f: F) -> f64 {
    f();
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    t.elapsed().as_secs_f64() / reps as f64
}

fn main() {
    let dev = Device::Cpu;
    let n = 4000 * 64;
    let x = Tensor::randn(0f32, 1.0, n, &dev).unwrap();
    let builtin = time(50, || {
        x.tanh().unwrap();
    });
    let fast = time(50, || {
        act::tanh(&x).unwrap();
    });
    println!(
        "tanh over {n} elements: candle {:.1} ns/elem, fast {:.2} ns/elem, ratio {:.1}x",
        builtin * 1e9 / n as f64,
        fast * 1e9 / n as f64,
        builtin / fast
    );

    let xs = x.to_vec1::<f32>().unwrap();
    let mut buf = xs.clone();
    let in_place = time(200, || {
        buf.copy_from_slice(&xs);
        act::tanh_in_place(&mut buf);
    });
    let mut small = xs[..4096].to_vec();
    let in_cache = time(20000, || {
        act::tanh_in_place(&mut small);
        small.iter_mut().for_each(|v| *v *= 4.0);
    });
    println!(
        "tanh kernel over a slice: {:.2} ns/elem ({n} elements, copy included), {:.2} ns/elem (4096, in L1)",
        in_place * 1e9 / n as f64,
        in_cache * 1e9 / 4096.0
    );

    let mut rng = seeded_rng(0);
    for activation in [Activation::Tanh, Activation::Relu] {
        let ac = MlpActorCritic::new(
            &Space::uniform_box(-1.0, 1.0, 4),
            &Space::Discrete(2),
            &[64, 64],
            activation,
            &mut rng,
        )
        .unwrap();
        let obs = [0.1f32, -0.2, 0.03, 0.4];
        let step = time(2000, || {
            ac.step(&obs, &mut rng).unwrap();
        });
        let batch = Tensor::randn(0f32, 1.0, (4000, 4), &dev).unwrap();
        let acts = Tensor::zeros(4000, candle_core::DType::F32, &dev).unwrap();
        let fwd = time(20, || {
            ac.pi.distribution(&batch).unwrap().log_prob(&acts).unwrap();
        });
        let fwd_bwd = time(20, || {
            let lp = ac.pi.distribution(&batch).unwrap().log_prob(&acts).unwrap();
            lp.mean_all().unwrap().backward().unwrap();
        });
        println!("{activation}: act step {:.1} us, batch-4000 pi forward {:.2} ms, forward+backward {:.2} ms",
            step * 1e6, fwd * 1e3, fwd_bwd * 1e3);
    }
}
