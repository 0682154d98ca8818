// Exercise 3.4: TRPO's step
// =========================
//
// WHAT TO DO
//   Write the two functions below: together they are the policy update of TRPO.
//
//   conjugate_gradient(avp, b, iters)
//     approximately solves A x = b for a symmetric positive definite A that you can only
//     multiply with (`avp(v)` is A v): start from x = 0 (so r = b - A x = b and p = r) and take
//     exactly `iters` steps (stop early only when r.r is below 1e-30):
//       alpha = (r.r) / (p.A p);   x <- x + alpha p;   r <- r - alpha A p;
//       beta  = (r_new.r_new) / (r_old.r_old);   p <- r + beta p
//
//   trpo_step(problem, s)
//     1. g = problem.grad(), the gradient of the surrogate at theta_old = problem.theta();
//     2. x = conjugate_gradient of (H + s.damping I) with g, where H v is
//        problem.fisher_vector_product(v) (it has no damping: add s.damping * v yourself);
//     3. alpha = sqrt(2 s.delta / (x^T H x)), so that the KL's quadratic model of the full step
//        1/2 (alpha x)^T H (alpha x) equals delta (use the damped H, as CG did);
//     4. for j in 0..s.backtrack_iters: set theta_old + s.backtrack_coeff^j alpha x and accept
//        it (return Some(j)) if problem.kl() <= s.delta and problem.surrogate() is at least
//        the surrogate before the step; if no j passes, put theta_old back and return None.
//
// WHERE IT IS EXPLAINED
//   The TRPO lesson (lessons/algo_trpo.md): "Key equations" (the natural gradient step, the
//   line search) and "Pseudocode", steps 6 to 9.
//
// HOW TO CHECK IT
//   spinup-tutor check 3.4            conjugate gradient on several systems, the step on three
//                                     fixed problems, then 15 TRPO steps on a contextual bandit
//   spinup-tutor hint 3.4
//
// RUST IN FOUR LINES
//   Vectors are `Vec<f64>` / `&[f64]`. `a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>()` is a
//   dot product; `for i in 0..x.len() { x[i] += alpha * p[i]; }` updates in place.
//   `let v2: Vec<f64> = v.iter().map(|vi| 2.0 * vi).collect();` makes a new vector.
//   `c.powi(j as i32)` is c^j; `t.sqrt()` a square root.

use spinup::grade::ex3_4::{StepSettings, TrpoProblem};

/// Approximately solve A x = b with `iters` steps of conjugate gradient; `avp(v)` is A v.
pub fn conjugate_gradient(avp: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64], iters: usize) -> Vec<f64> {
    // YOUR CODE HERE (the placeholder returns x = 0).
    let _ = (avp, iters);
    vec![0.0; b.len()]
}

/// One TRPO policy update on `problem`; returns the accepted backtracking step j, or None
/// (with theta_old restored) when the line search finds no acceptable step.
pub fn trpo_step(problem: &mut dyn TrpoProblem, s: &StepSettings) -> Option<usize> {
    // YOUR CODE HERE (the placeholder leaves the policy where it is).
    let _ = (problem, s);
    None
}

// The check hands your two functions to the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex3_4::serve(conjugate_gradient, trpo_step)
}
