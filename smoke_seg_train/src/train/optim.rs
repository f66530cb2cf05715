//! AdamW (decoupled weight decay, as `torch.optim.AdamW`), with its moment estimates kept as
//! named tensors so a checkpoint holds them and a resumed run continues exactly.

use std::collections::BTreeMap;

use tch::nn::VarStore;
use tch::Tensor;

/// AdamW over the trainable variables of a var store, by name.
pub struct AdamW {
    pub lr: f64,
    pub weight_decay: f64,
    pub betas: (f64, f64),
    pub eps: f64,
    pub step: i64,
    params: Vec<(String, Tensor)>,
    /// Each parameter's share of `lr` (1 unless [`AdamW::scale_lr`] set it).
    scales: Vec<f64>,
    m: BTreeMap<String, Tensor>,
    v: BTreeMap<String, Tensor>,
}

/// Name prefixes of the moment tensors in a checkpoint.
pub const M_PREFIX: &str = "adamw.exp_avg.";
pub const V_PREFIX: &str = "adamw.exp_avg_sq.";

impl AdamW {
    pub fn new(vs: &VarStore, lr: f64, weight_decay: f64) -> Self {
        let mut params: Vec<(String, Tensor)> = vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let m = params.iter().map(|(n, t)| (n.clone(), t.zeros_like())).collect();
        let v = params.iter().map(|(n, t)| (n.clone(), t.zeros_like())).collect();
        let scales = vec![1.0; params.len()];
        AdamW { lr, weight_decay, betas: (0.9, 0.999), eps: 1e-8, step: 0, params, scales, m, v }
    }

    /// From now on the parameters whose names start with `prefix` step at `scale` times `lr`
    /// (their weight decay too, as a torch parameter group's learning rate).
    pub fn scale_lr(&mut self, prefix: &str, scale: f64) {
        for ((name, _), s) in self.params.iter().zip(&mut self.scales) {
            if name.starts_with(prefix) {
                *s = scale;
            }
        }
    }

    pub fn zero_grad(&mut self) {
        for (_, p) in &self.params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.detach_().zero_();
            }
        }
    }

    /// One update of every parameter that has a gradient.
    pub fn step(&mut self) {
        self.step += 1;
        let (b1, b2) = self.betas;
        let bc1 = 1.0 - b1.powi(self.step as i32);
        let bc2 = 1.0 - b2.powi(self.step as i32);
        tch::no_grad(|| {
            for ((name, p), scale) in self.params.iter().zip(&self.scales) {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let (Some(m), Some(v)) = (self.m.get(name), self.v.get(name)) else { continue };
                let lr = self.lr * scale;
                let mut p = p.shallow_clone();
                let _ = p.g_mul_scalar_(1.0 - lr * self.weight_decay);
                let mut m = m.shallow_clone();
                let _ = m.g_mul_scalar_(b1).g_add_(&(&g * (1.0 - b1)));
                let mut v = v.shallow_clone();
                let _ = v.g_mul_scalar_(b2).g_add_(&(&g * &g * (1.0 - b2)));
                let denom = (&v / bc2).sqrt() + self.eps;
                let _ = p.g_sub_(&(&m / &denom * (lr / bc1)));
            }
        });
    }

    /// The moment estimates as named tensors, for a checkpoint.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (n, t) in &self.m {
            out.push((format!("{M_PREFIX}{n}"), t.shallow_clone()));
        }
        for (n, t) in &self.v {
            out.push((format!("{V_PREFIX}{n}"), t.shallow_clone()));
        }
        out
    }

    /// Restores moment estimates from checkpoint tensors (missing ones stay zero).
    pub fn load_state(&mut self, tensors: &BTreeMap<String, Tensor>, step: i64) {
        self.step = step;
        tch::no_grad(|| {
            for (prefix, store) in [(M_PREFIX, &self.m), (V_PREFIX, &self.v)] {
                for (n, t) in store {
                    if let Some(src) = tensors.get(&format!("{prefix}{n}")).filter(|s| s.size() == t.size()) {
                        t.shallow_clone().copy_(src);
                    }
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_torch_adamw_on_a_quadratic() {
        // One parameter x = 1, loss x^2 (grad 2x), lr 0.1, wd 0.01: torch.optim.AdamW gives
        // x1 = 1 * (1 - 0.001) - 0.1 * m_hat / (sqrt(v_hat) + eps) = 0.999 - 0.1 = 0.899.
        let vs = VarStore::new(tch::Device::Cpu);
        let x = vs.root().var("x", &[1], tch::nn::Init::Const(1.0));
        let mut opt = AdamW::new(&vs, 0.1, 0.01);
        opt.zero_grad();
        x.square().sum(tch::Kind::Float).backward();
        opt.step();
        let x1 = x.double_value(&[0]);
        assert!((x1 - 0.899).abs() < 1e-6, "{x1}");
        let st = opt.state();
        assert_eq!(st.len(), 2);
        let mut fresh = AdamW::new(&vs, 0.1, 0.01);
        fresh.load_state(&st.into_iter().collect(), 1);
        assert_eq!(fresh.m["x"].double_value(&[0]), opt.m["x"].double_value(&[0]));
    }

    #[test]
    fn a_scaled_parameter_steps_its_share_of_the_learning_rate() {
        // Two parameters at 1 with the same gradient: the first Adam step moves each by its
        // learning rate (m_hat / sqrt(v_hat) = 1), so "enc.x" moves a tenth of "head.x".
        let vs = VarStore::new(tch::Device::Cpu);
        let enc = vs.root().sub("enc").var("x", &[1], tch::nn::Init::Const(1.0));
        let head = vs.root().sub("head").var("x", &[1], tch::nn::Init::Const(1.0));
        let mut opt = AdamW::new(&vs, 0.1, 0.0);
        opt.scale_lr("enc.", 0.1);
        opt.zero_grad();
        (enc.square() + head.square()).sum(tch::Kind::Float).backward();
        opt.step();
        let (de, dh) = (1.0 - enc.double_value(&[0]), 1.0 - head.double_value(&[0]));
        assert!((dh - 0.1).abs() < 1e-6 && (de - 0.01).abs() < 1e-6, "{de} {dh}");
    }
}
