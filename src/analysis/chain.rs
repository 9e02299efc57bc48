//! The chain that measures cost as a system grows (`bench --chain`, `tools/chain_model.py`):
//! `n` 2 kg masses, mass `i` on a hardening Kelvin-Voigt mount (`k0 (1 + 0.1 X^2)`, `X` in
//! mm p-p, constant damping, as `data/models/two_mass_chain_hardening.toml`) to mass `i - 1`,
//! the first to ground, 1 N on the last: a fold at every resonance it hardens.

/// The model file (TOML) of the chain of `n` masses.
pub fn chain_model_text(n: usize) -> String {
    let mut t = format!("name = \"chain of {n} masses on hardening rubber mounts\"\n\n");
    for i in 1..=n {
        t += &format!("[[body]]\nname = \"m{i}\"\nmass_kg = 2.0\n\n");
    }
    for i in 1..=n {
        let below = if i == 1 { "ground".to_string() } else { format!("m{}", i - 1) };
        t += &format!(
            "[[mount]]\nname = \"k{i}\"\nbetween = [\"m{i}\", \"{below}\"]\nk_n_per_m = [4000.0, 0.0, 400.0]\nc_n_s_per_m = 2.5\n\n"
        );
    }
    t + &format!("[[force]]\non = \"m{n}\"\namplitude_n = 1.0\n")
}
