//! `cargo bench --bench td3_update_parts`: CPU time of the parts
//! of one update (thread CPU time, so other processes on the machine do not count).
//! With `TD3_LOOP_ONLY=n`, only n whole updates run (for a profiler).
use candle_core::{Device, Tensor};
use spinup::algos::replay::ReplayBuffer;
use spinup::algos::td3::{compute_loss_pi, compute_loss_q, Td3ActorCritic, Td3Config};
use spinup::nn::{self, distributions::standard_normal, Adam};

fn cpu_now() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn time(label: &str, reps: usize, mut f: impl FnMut()) {
    f();
    let t = cpu_now();
    for _ in 0..reps {
        f();
    }
    println!(
        "{label:>40}: {:8.1} us",
        (cpu_now() - t) * 1e6 / reps as f64
    );
}

fn main() {
    nn::single_threaded();
    let _flush = nn::flush_denormals();
    let loop_only = std::env::var_os("TD3_LOOP_ONLY").is_some();
    let cfg = Td3Config::default();
    let mut rng = nn::seeded_rng(0);
    let ac = Td3ActorCritic::new(3, 1, 2.0, &cfg.ac_kwargs, &mut rng).unwrap();
    let ac_targ = Td3ActorCritic::new(3, 1, 2.0, &cfg.ac_kwargs, &mut rng).unwrap();
    let (params, targ) = (ac.params(), ac_targ.params());
    let q_params = ac.q_params();
    let mut buf = ReplayBuffer::new(3, 1, 100_000);
    for i in 0..20_000 {
        let x = (i as f32 * 0.01).sin();
        buf.store(&[x, -x, 0.5 * x], &[x], -x * x, &[x, x, x], false);
    }
    let mut q_opt = Adam::new(q_params, 1e-3);
    let mut pi_opt = Adam::new(&ac.pi.params, 1e-3);
    let reps = 300;
    if !loop_only {
        let x = Tensor::randn(0f32, 1.0, (100, 256), &Device::Cpu).unwrap();
        let w = Tensor::randn(0f32, 1.0, (256, 256), &Device::Cpu).unwrap();
        time("matmul [100,256]x[256,256]", reps, || {
            x.matmul(&w).unwrap();
        });
        time("matmul [256,100]x[100,256]", reps, || {
            x.t().unwrap().matmul(&x).unwrap();
        });
        let data = buf.sample_batch(100, &mut rng).unwrap();
        let noise = standard_normal(&[100, 1], &mut rng).unwrap();
        time("sample_batch", reps, || {
            buf.sample_batch(100, &mut rng).unwrap();
        });
        time("q1 forward", reps, || {
            ac.q1.forward(&data.obs, &data.act).unwrap();
        });
        time("compute_loss_q", reps, || {
            compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg).unwrap();
        });
        time("compute_loss_q + backward", reps, || {
            compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg)
                .unwrap()
                .0
                .backward()
                .unwrap();
        });
        let grads = compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg)
            .unwrap()
            .0
            .backward()
            .unwrap();
        time("q flat_grad", reps, || {
            q_params.flat_grad(&grads).unwrap();
        });
        let g = q_params.flat_grad(&grads).unwrap();
        time("q adam step", reps, || {
            q_opt.step(q_params, &g).unwrap();
        });
        time("compute_loss_pi + backward", reps, || {
            compute_loss_pi(&ac, &data).unwrap().backward().unwrap();
        });
        let grads = compute_loss_pi(&ac, &data).unwrap().backward().unwrap();
        time("pi flat_grad + adam", reps, || {
            pi_opt
                .step(&ac.pi.params, &ac.pi.params.flat_grad(&grads).unwrap())
                .unwrap();
        });
        time("polyak (all targets)", reps, || {
            targ.polyak_from(params, 0.995).unwrap();
        });
        time("act (one observation)", reps, || {
            ac.act(&[0.1, 0.2, 0.3]).unwrap();
        });
    }
    let reps = match std::env::var("TD3_LOOP_ONLY")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        Some(n) => n,
        None if loop_only => 2000,
        None => reps,
    };
    let t = cpu_now();
    for j in 0..reps {
        let data = buf.sample_batch(100, &mut rng).unwrap();
        let noise = standard_normal(&[100, 1], &mut rng).unwrap();
        let (loss_q, info) = compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg).unwrap();
        let grads = loss_q.backward().unwrap();
        q_opt
            .step(q_params, &q_params.flat_grad(&grads).unwrap())
            .unwrap();
        let _ = (loss_q.to_scalar::<f32>().unwrap(), info);
        if j % 2 == 0 {
            let loss_pi = compute_loss_pi(&ac, &data).unwrap();
            let grads = loss_pi.backward().unwrap();
            pi_opt
                .step(&ac.pi.params, &ac.pi.params.flat_grad(&grads).unwrap())
                .unwrap();
            targ.polyak_from(params, 0.995).unwrap();
        }
    }
    println!(
        "{:>40}: {:8.1} us",
        "whole update (average)",
        (cpu_now() - t) * 1e6 / reps as f64
    );
}
