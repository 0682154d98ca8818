//! Communication between data-parallel workers: Spinning Up's `mpi_tools` and `mpi_pytorch`.
//!
//! With `--cpu N`, N workers run the same algorithm function. Each has its own copy of the
//! environment (seeded `seed + 10000 * rank`) and collects `steps_per_epoch / N` steps; before
//! every optimizer step they average their gradients (Spinning Up's `mpi_avg_grads`), so that
//! identical Adam steps on identical averaged gradients keep every worker's parameters identical
//! to the parameters rank 0 broadcast at the start (`sync_params`). Only rank 0 writes files.
//!
//! A [`Comm`] is one worker's handle on the group:
//! - [`SingleComm`]: one worker, every operation is the identity;
//! - [`ThreadComm`]: N threads of this process (`--cpu N`), exchanging through shared memory;
//! - `MpiComm` (cargo feature `mpi`): N processes started by `mpirun -np N`.
//!
//! Every reduction is computed the same way by every worker, in rank order and in f64, so its
//! result does not depend on timing and is bit-for-bit the same on all workers and on both
//! multi-worker backends.

use std::sync::{Arc, Condvar, Mutex};

use anyhow::{anyhow, Result};

/// One worker's view of the group of workers.
pub trait Comm {
    /// This worker's index, 0..size (Spinning Up's `proc_id()`).
    fn rank(&self) -> usize;
    /// Number of workers (`num_procs()`).
    fn size(&self) -> usize;
    /// Every worker's `xs`, concatenated in rank order, returned to every worker.
    fn all_gather_f64(&self, xs: &[f64]) -> Result<Vec<f64>>;
    /// Overwrite `x` on every worker with root's `x`.
    fn broadcast(&self, x: &mut [f32], root: usize) -> Result<()>;

    /// Replace `x` by its element-wise mean over the workers (`mpi_avg`, `mpi_avg_grads`).
    fn allreduce_mean(&self, x: &mut [f32]) -> Result<()> {
        if self.size() == 1 {
            return Ok(());
        }
        let xs: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let all = self.all_gather_f64(&xs)?;
        let n = self.size() as f64;
        for (i, xi) in x.iter_mut().enumerate() {
            // Sum in rank order, so every worker gets the same bits.
            let sum: f64 = (0..self.size()).map(|r| all[r * xs.len() + i]).sum();
            *xi = (sum / n) as f32;
        }
        Ok(())
    }

    /// Replace `x` by its element-wise sum over the workers (`mpi_sum`).
    fn allreduce_sum_f64(&self, x: &mut [f64]) -> Result<()> {
        if self.size() == 1 {
            return Ok(());
        }
        let all = self.all_gather_f64(x)?;
        let len = x.len();
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = (0..self.size()).map(|r| all[r * len + i]).sum();
        }
        Ok(())
    }

    /// The mean over the workers of scalars such as a loss (`mpi_avg`).
    fn mean_f64(&self, x: f64) -> Result<f64> {
        let mut v = [x];
        self.allreduce_sum_f64(&mut v)?;
        Ok(v[0] / self.size() as f64)
    }

    /// All workers' values, for statistics over the whole batch. Unlike `all_gather_f64`, the
    /// workers may hold different numbers of values.
    fn gather_f64(&self, xs: &[f64]) -> Result<Vec<f64>> {
        if self.size() == 1 {
            return Ok(xs.to_vec());
        }
        let counts = self.all_gather_f64(&[xs.len() as f64])?;
        let longest = counts.iter().fold(0f64, |a, &b| a.max(b)) as usize;
        let mut padded = xs.to_vec();
        padded.resize(longest, 0.0);
        let all = self.all_gather_f64(&padded)?;
        let mut out = Vec::new();
        for (r, &c) in counts.iter().enumerate() {
            out.extend_from_slice(&all[r * longest..r * longest + c as usize]);
        }
        Ok(out)
    }
}

/// Mean and population standard deviation of `xs` over all workers (Spinning Up's
/// `mpi_statistics_scalar`): mean = sum / n, std = sqrt(sum (x - mean)^2 / n), each sum taken
/// over every worker's values. One worker gives exactly [`crate::logx::stats`]'s mean and std.
pub fn statistics_scalar(comm: &dyn Comm, xs: &[f64]) -> Result<(f64, f64)> {
    let mut sum_n = [xs.iter().sum::<f64>(), xs.len() as f64];
    comm.allreduce_sum_f64(&mut sum_n)?;
    let mean = sum_n[0] / sum_n[1];
    let mut sq = [xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>()];
    comm.allreduce_sum_f64(&mut sq)?;
    Ok((mean, (sq[0] / sum_n[1]).sqrt()))
}

/// Spinning Up's EpochLogger takes statistics over every worker's stored values: replace this
/// worker's values of each key by all workers' (then `log_tabular` sees the whole batch).
pub fn share_stored(
    comm: &dyn Comm,
    logger: &mut crate::logx::EpochLogger,
    keys: &[&str],
) -> Result<()> {
    if comm.size() == 1 {
        return Ok(());
    }
    for key in keys {
        let all = comm.gather_f64(logger.stored(key))?;
        logger.set_stored(key, all);
    }
    Ok(())
}

/// Give every worker rank 0's parameters (Spinning Up's `sync_params`).
pub fn sync_params(comm: &dyn Comm, params: &crate::nn::ParamSet) -> Result<()> {
    if comm.size() == 1 {
        return Ok(());
    }
    let mut theta = params.flat()?;
    comm.broadcast(&mut theta, 0)?;
    params.set_flat(&theta)?;
    Ok(())
}

/// True on every worker when `flag` is true on any (e.g. worker 0 was asked to stop).
pub fn any(comm: &dyn Comm, flag: bool) -> Result<bool> {
    let mut n = [f64::from(u8::from(flag))];
    comm.allreduce_sum_f64(&mut n)?;
    Ok(n[0] > 0.0)
}

/// Checks that every worker holds exactly the same parameters `theta` (a debugging aid for
/// `--cpu N`, used by the tests): an error names the first differing position.
pub fn check_in_sync(comm: &dyn Comm, theta: &[f32], what: &str) -> Result<()> {
    if comm.size() == 1 {
        return Ok(());
    }
    let mine: Vec<f64> = theta.iter().map(|&v| v as f64).collect();
    let all = comm.all_gather_f64(&mine)?;
    let n = mine.len();
    for r in 1..comm.size() {
        if let Some(i) = (0..n).find(|&i| all[r * n + i].to_bits() != all[i].to_bits()) {
            return Err(anyhow!(
                "{what}: worker {r} has {} at position {i} where worker 0 has {}",
                all[r * n + i],
                all[i]
            ));
        }
    }
    Ok(())
}

/// One worker alone: every collective operation returns its input.
pub struct SingleComm;

impl Comm for SingleComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather_f64(&self, xs: &[f64]) -> Result<Vec<f64>> {
        Ok(xs.to_vec())
    }
    fn broadcast(&self, _x: &mut [f32], _root: usize) -> Result<()> {
        Ok(())
    }
}

/// The error a worker gets when another worker of its group has stopped with an error.
#[derive(Debug)]
pub struct PeerFailed;

impl std::fmt::Display for PeerFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("another worker stopped")
    }
}

impl std::error::Error for PeerFailed {}

/// The exchange area shared by the threads of a group.
struct Shared {
    size: usize,
    state: Mutex<Round>,
    turn: Condvar,
}

/// One collective operation in progress: the workers that arrived have left their values.
struct Round {
    slots: Vec<Option<Vec<f64>>>,
    arrived: usize,
    /// Counts completed rounds; a waiting worker leaves when it changes.
    generation: u64,
    /// All workers' values of the last completed round, in rank order.
    result: Arc<Vec<Vec<f64>>>,
    aborted: bool,
}

/// A worker thread's handle: N of them are made together by [`ThreadComm::group`].
pub struct ThreadComm {
    rank: usize,
    shared: Arc<Shared>,
}

impl ThreadComm {
    /// Handles for `n` workers, ranks 0..n, to be moved into one thread each.
    pub fn group(n: usize) -> Vec<ThreadComm> {
        let n = n.max(1);
        let shared = Arc::new(Shared {
            size: n,
            state: Mutex::new(Round {
                slots: vec![None; n],
                arrived: 0,
                generation: 0,
                result: Arc::new(Vec::new()),
                aborted: false,
            }),
            turn: Condvar::new(),
        });
        (0..n)
            .map(|rank| ThreadComm {
                rank,
                shared: Arc::clone(&shared),
            })
            .collect()
    }

    /// Wake every waiting worker with [`PeerFailed`]: called when this worker stops with an error.
    pub fn abort(&self) {
        if let Ok(mut st) = self.shared.state.lock() {
            st.aborted = true;
        }
        self.shared.turn.notify_all();
    }

    /// Leave `xs` and wait until every worker has left its values; returns all of them.
    ///
    /// The last worker to arrive publishes the round and wakes the others. A fast worker may
    /// start the next round while a slow one is still reading `result`: the next round can only
    /// complete (and replace `result`) once the slow worker has arrived in it too.
    fn exchange(&self, xs: Vec<f64>) -> Result<Arc<Vec<Vec<f64>>>> {
        let sh = &self.shared;
        let mut st = sh.state.lock().map_err(|_| PeerFailed)?;
        if st.aborted {
            return Err(PeerFailed.into());
        }
        st.slots[self.rank] = Some(xs);
        st.arrived += 1;
        if st.arrived == sh.size {
            let all: Vec<Vec<f64>> = st
                .slots
                .iter_mut()
                .map(|s| s.take().unwrap_or_default())
                .collect();
            st.result = Arc::new(all);
            st.arrived = 0;
            st.generation += 1;
            sh.turn.notify_all();
            return Ok(Arc::clone(&st.result));
        }
        let gen = st.generation;
        while st.generation == gen {
            if st.aborted {
                return Err(PeerFailed.into());
            }
            st = sh.turn.wait(st).map_err(|_| PeerFailed)?;
        }
        Ok(Arc::clone(&st.result))
    }
}

impl Drop for ThreadComm {
    fn drop(&mut self) {
        // A worker that panicked must not leave the others waiting for it.
        if std::thread::panicking() {
            self.abort();
        }
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.size
    }
    fn all_gather_f64(&self, xs: &[f64]) -> Result<Vec<f64>> {
        if self.size() == 1 {
            return Ok(xs.to_vec());
        }
        let all = self.exchange(xs.to_vec())?;
        if all.iter().any(|v| v.len() != xs.len()) {
            return Err(anyhow!("workers exchanged vectors of different lengths"));
        }
        Ok(all.iter().flatten().copied().collect())
    }
    fn broadcast(&self, x: &mut [f32], root: usize) -> Result<()> {
        if self.size() == 1 {
            return Ok(());
        }
        let mine = if self.rank == root {
            x.iter().map(|&v| v as f64).collect()
        } else {
            Vec::new()
        };
        let all = self.exchange(mine)?;
        let theirs = all
            .get(root)
            .filter(|v| v.len() == x.len())
            .ok_or_else(|| anyhow!("broadcast from worker {root}: wrong length"))?;
        for (xi, v) in x.iter_mut().zip(theirs) {
            *xi = *v as f32;
        }
        Ok(())
    }
}

/// Run `body` on `n` workers: rank 0 on the calling thread, the others on scoped threads, each
/// with its own [`ThreadComm`]. Returns rank 0's result, or the first real error of any worker.
pub fn run_threads<T, F>(n: usize, body: F) -> Result<T>
where
    F: Fn(&dyn Comm) -> Result<T> + Sync,
    T: Send,
{
    if n <= 1 {
        return body(&SingleComm);
    }
    // Worker threads must not each start a pool of matrix-product threads.
    crate::nn::single_threaded();
    let mut comms = ThreadComm::group(n).into_iter();
    let Some(root) = comms.next() else {
        return body(&SingleComm);
    };
    let run = |c: &ThreadComm| -> Result<T> {
        let r = body(c);
        if r.is_err() {
            c.abort();
        }
        r
    };
    std::thread::scope(|s| {
        let handles: Vec<_> = comms
            .map(|c| {
                let run = &run;
                s.spawn(move || run(&c))
            })
            .collect();
        // A panic of worker 0 must release the others before the scope waits for them.
        let first = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&root)));
        if first.is_err() {
            root.abort();
        }
        let mut errors = Vec::new();
        for h in handles {
            match h.join() {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => errors.push(e),
                Err(_) => {
                    root.abort();
                    errors.push(anyhow!("a worker thread panicked"));
                }
            }
        }
        // Report the worker that failed first, not the ones stopped because of it.
        let first = match first {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        let mut all_errors: Vec<anyhow::Error> = Vec::new();
        let first = match first {
            Ok(v) => Some(v),
            Err(e) => {
                all_errors.push(e);
                None
            }
        };
        all_errors.extend(errors);
        if let Some(i) = all_errors
            .iter()
            .position(|e| e.downcast_ref::<PeerFailed>().is_none())
        {
            return Err(all_errors.swap_remove(i));
        }
        if let Some(e) = all_errors.pop() {
            return Err(e);
        }
        first.ok_or_else(|| anyhow!("worker 0 stopped without a result"))
    })
}

#[cfg(feature = "mpi")]
pub use self::mpi_comm::MpiComm;

#[cfg(feature = "mpi")]
mod mpi_comm {
    //! The MPI backend: the same operations over `MPI_COMM_WORLD`, for `mpirun -np N`.
    use super::*;
    use mpi::traits::*;

    /// One MPI process's handle; the first one made initialises MPI for the process.
    pub struct MpiComm {
        world: mpi::topology::SimpleCommunicator,
        // Finalises MPI when the process is done with it.
        _universe: mpi::environment::Universe,
    }

    impl MpiComm {
        /// `Ok(None)` when the process was not started by an MPI launcher (or by one with a
        /// single process): then the run uses threads or one worker.
        pub fn from_env() -> Result<Option<MpiComm>> {
            if super::launched_processes().unwrap_or(1) <= 1 {
                return Ok(None);
            }
            let universe = mpi::initialize()
                .ok_or_else(|| anyhow!("MPI was already initialised in this process"))?;
            let world = universe.world();
            Ok(Some(MpiComm {
                world,
                _universe: universe,
            }))
        }

        /// Stop every process of the job: a worker that failed alone would leave the others
        /// waiting in a collective operation for ever.
        pub fn abort(&self, code: i32) -> ! {
            self.world.abort(code)
        }
    }

    impl Comm for MpiComm {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }
        fn size(&self) -> usize {
            self.world.size() as usize
        }
        fn all_gather_f64(&self, xs: &[f64]) -> Result<Vec<f64>> {
            let mut all = vec![0f64; xs.len() * self.size()];
            self.world.all_gather_into(xs, &mut all[..]);
            Ok(all)
        }
        fn broadcast(&self, x: &mut [f32], root: usize) -> Result<()> {
            self.world.process_at_rank(root as i32).broadcast_into(x);
            Ok(())
        }
    }
}

/// The number of processes an MPI launcher started this one with (Open MPI's
/// `OMPI_COMM_WORLD_SIZE`, MPICH's `PMI_SIZE`), or `None` outside `mpirun`.
pub fn launched_processes() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"]
        .iter()
        .find_map(|k| std::env::var(k).ok())
        .and_then(|v| v.trim().parse().ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_average_sum_gather_and_broadcast() {
        let out = run_threads(3, |c| {
            let r = c.rank() as f32;
            let mut g = vec![r, 10.0 * r];
            c.allreduce_mean(&mut g)?;
            let mut s = [c.rank() as f64 + 1.0];
            c.allreduce_sum_f64(&mut s)?;
            let gathered = c.gather_f64(&vec![c.rank() as f64; c.rank()])?;
            let mut b = vec![c.rank() as f32 + 0.5; 2];
            c.broadcast(&mut b, 2)?;
            let (mean, std) = statistics_scalar(c, &[c.rank() as f64])?;
            Ok((g, s[0], gathered, b, mean, std))
        })
        .unwrap();
        assert_eq!(out.0, vec![1.0, 10.0]);
        assert_eq!(out.1, 6.0);
        assert_eq!(out.2, vec![1.0, 2.0, 2.0]);
        assert_eq!(out.3, vec![2.5, 2.5]);
        assert_eq!(out.4, 1.0);
        assert!((out.5 - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn many_rounds_give_the_same_bits_on_every_worker() {
        let out = run_threads(2, |c| {
            let mut acc = Vec::new();
            for k in 0..200 {
                let mut g: Vec<f32> = (0..17)
                    .map(|i| ((i + k) as f32 * 0.37 + c.rank() as f32).sin())
                    .collect();
                c.allreduce_mean(&mut g)?;
                acc.extend(g);
            }
            check_in_sync(c, &acc, "test")?;
            Ok(acc.len())
        })
        .unwrap();
        assert_eq!(out, 200 * 17);
    }

    #[test]
    fn a_difference_between_workers_is_caught() {
        let err =
            run_threads(2, |c| check_in_sync(c, &[1.0, c.rank() as f32], "params")).unwrap_err();
        assert!(err.to_string().contains("position 1"), "{err}");
    }

    #[test]
    fn a_failing_worker_releases_the_others_and_its_error_is_reported() {
        let err = run_threads(3, |c| -> Result<()> {
            if c.rank() == 1 {
                anyhow::bail!("env exploded");
            }
            let mut g = vec![1.0f32];
            loop {
                c.allreduce_mean(&mut g)?;
            }
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "env exploded");
    }
}
