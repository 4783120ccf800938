//! The exact reference for the SMI tests: the coordinate bounds of the set of θ consistent
//! with a prior ball and all data, {‖θ − θc0‖² ≤ p0} ∩ {|y_j − φ_jᵀθ| ≤ 1} (the slabs
//! of the normalised data make it a polytope, the ball an SOC cone), solved with clarabel.
//! Shared by identifier/tests/obe_properties.rs and tests/unknown_bounds.rs (`#[path]`).

/// Minimises (`sign` = 1) or maximises (`sign` = −1) θ_i over
/// {‖θ − θc0‖² ≤ p0} ∩ {|y_j − φ_jᵀθ| ≤ 1}. Returns θ_i at the optimum if solved.
pub fn exact_bound(theta_c0: &[f64], p0: f64, data: &[(Vec<f64>, f64)], i: usize, sign: f64) -> Option<f64> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    };
    let p = theta_c0.len();
    let n = data.len();
    // A θ + s = b, s ∈ K
    let (mut ri, mut ci, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::with_capacity(2 * n + p + 1);
    for (j, (phi, y)) in data.iter().enumerate() {
        for (k, &v) in phi.iter().enumerate() {
            // φᵀθ ≤ y + 1
            ri.push(2 * j);
            ci.push(k);
            vals.push(v);
            // −φᵀθ ≤ 1 − y
            ri.push(2 * j + 1);
            ci.push(k);
            vals.push(-v);
        }
        b.push(y + 1.0);
        b.push(1.0 - y);
    }
    // (√p0, θ − θc0) ∈ SOC: s_0 = √p0, s_{1+k} = θ_k − θc0_k = −θc0_k − (−θ_k)
    b.push(p0.sqrt());
    for (k, &c) in theta_c0.iter().enumerate() {
        ri.push(2 * n + 1 + k);
        ci.push(k);
        vals.push(-1.0);
        b.push(-c);
    }
    let a = CscMatrix::new_from_triplets(2 * n + p + 1, p, ri, ci, vals);
    let pz = CscMatrix::<f64>::zeros((p, p));
    let mut q = vec![0.0; p];
    q[i] = sign;
    let cones = [NonnegativeConeT(2 * n), SecondOrderConeT(p + 1)];
    let settings = DefaultSettings { verbose: false, ..DefaultSettings::default() };
    let mut solver = DefaultSolver::new(&pz, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    if solver.solution.status == SolverStatus::Solved {
        Some(solver.solution.x[i])
    } else {
        None
    }
}
