// Exercise 3.4, worked solution: TRPO's step.
//
// TRPO maximises the surrogate advantage inside a KL ball. To first order in the objective
// (gradient g) and second order in the KL (Fisher matrix H), the best step is proportional to
// H^-1 g; its length makes the quadratic KL model equal delta. Conjugate gradient finds H^-1 g
// with a few products H v, never forming H. Because the models are approximations, the line
// search shrinks the step until the true KL is within delta and the surrogate really improves.

use spinup::grade::ex3_4::{StepSettings, TrpoProblem};

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Approximately solve A x = b with `iters` steps of conjugate gradient; `avp(v)` is A v.
pub fn conjugate_gradient(avp: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64], iters: usize) -> Vec<f64> {
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec(); // the residual b - A x, with x = 0
    let mut p = r.clone(); // the search direction
    let mut r_dot_old = dot(&r, &r);
    for _ in 0..iters {
        if r_dot_old < 1e-30 {
            break;
        }
        let z = avp(&p);
        let alpha = r_dot_old / dot(&p, &z);
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * z[i];
        }
        let r_dot_new = dot(&r, &r);
        // The new direction is conjugate (A-orthogonal) to the previous ones.
        let beta = r_dot_new / r_dot_old;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        r_dot_old = r_dot_new;
    }
    x
}

/// One TRPO policy update on `problem`; returns the accepted backtracking step j, or None
/// (with theta_old restored) when the line search finds no acceptable step.
pub fn trpo_step(problem: &mut dyn TrpoProblem, s: &StepSettings) -> Option<usize> {
    let theta_old = problem.theta();
    let g = problem.grad();
    // (H + damping I) v: the damping keeps CG stable where H is nearly singular.
    let damped = |v: &[f64]| -> Vec<f64> {
        problem
            .fisher_vector_product(v)
            .iter()
            .zip(v)
            .map(|(hv, vi)| hv + s.damping * vi)
            .collect()
    };
    let x = conjugate_gradient(&damped, &g, s.cg_iters);
    // 1/2 alpha^2 x^T H x = delta.
    let alpha = (2.0 * s.delta / dot(&x, &damped(&x))).sqrt();

    let surr_old = problem.surrogate();
    for j in 0..s.backtrack_iters {
        let coeff = s.backtrack_coeff.powi(j as i32);
        // Always from theta_old: only the step shrinks.
        let theta: Vec<f64> = theta_old
            .iter()
            .zip(&x)
            .map(|(t, xi)| t + coeff * alpha * xi)
            .collect();
        problem.set_theta(&theta);
        if problem.kl() <= s.delta && problem.surrogate() >= surr_old {
            return Some(j);
        }
    }
    problem.set_theta(&theta_old);
    None
}

fn main() {
    spinup::grade::ex3_4::serve(conjugate_gradient, trpo_step)
}
