//! The bending force of (M) is the negative first variation of the discrete Helfrich
//! energy on a surface where ∇_S H and β do not vanish (the perturbed sphere): the relative
//! gap |dE/dε + F(W)|/|F(W)| must fall at least like h^{k−1} (H from (K) is O(h^{k−1}) in
//! L², and F(W) = ∫(−Δ_S H − βH) ν·W after integration by parts), with the 0.3
//! allowance. A wrong sign, a missing β term or a wrong ∇_S(ν·φ) leaves an O(1) gap (EOC 0).

use fds_gpu::measure::eoc;
use fds_gpu::verify::bending::bending_variation;

fn check(k: usize, levels: [usize; 2]) {
    let v: Vec<_> = levels
        .iter()
        .map(|&l| bending_variation(l, k).unwrap())
        .collect();
    let h = [v[0].h, v[1].h];
    let g = [v[0].relative_gap(), v[1].relative_gap()];
    let o = eoc(&h, &g)[0];
    println!("k = {k}, levels {levels:?}: {v:?}, gaps {g:?}, EOC {o:.2}");
    assert!(o >= k as f64 - 1.0 - 0.3, "k = {k}: gap EOC {o:.2}");
}

#[test]
fn bending_force_is_the_energy_variation_k2() {
    check(2, [3, 4]);
}

/// Levels 4 → 5: at level 3 → 4 the k = 3 gap is still pre-asymptotic (7.6e−4 → 5.8e−4).
#[test]
fn bending_force_is_the_energy_variation_k3() {
    check(3, [4, 5]);
}
