//! A named, ordered set of trainable parameters.
//!
//! Networks register their weights here. The set can flatten all parameters (or their gradients)
//! into one vector `theta` — the view TRPO's conjugate gradient, Adam, gradient averaging across
//! workers and checkpoints all use — and write such a vector back.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{backprop::GradStore, Device, Result, Tensor, Var};

#[derive(Clone, Default)]
pub struct ParamSet {
    names: Vec<String>,
    vars: Vec<Var>,
}

impl ParamSet {
    pub fn new() -> Self {
        Self::default()
    }

    /// Register a new parameter holding `data` with `shape`.
    pub fn add(&mut self, name: impl Into<String>, data: Vec<f32>, shape: &[usize]) -> Result<Var> {
        let t = Tensor::from_vec(data, shape, &Device::Cpu)?;
        let v = Var::from_tensor(&t)?;
        self.names.push(name.into());
        self.vars.push(v.clone());
        Ok(v)
    }

    /// Add every parameter of `other` under `prefix.`.
    pub fn extend(&mut self, prefix: &str, other: &ParamSet) {
        for (n, v) in other.names.iter().zip(&other.vars) {
            self.names.push(format!("{prefix}.{n}"));
            self.vars.push(v.clone());
        }
    }

    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Total number of scalars.
    pub fn numel(&self) -> usize {
        self.vars.iter().map(|v| v.elem_count()).sum()
    }

    /// All parameters concatenated into one vector.
    pub fn flat(&self) -> Result<Vec<f32>> {
        let mut out = Vec::with_capacity(self.numel());
        for v in &self.vars {
            out.extend(v.as_tensor().flatten_all()?.to_vec1::<f32>()?);
        }
        Ok(out)
    }

    /// Overwrite all parameters from one flat vector.
    pub fn set_flat(&self, theta: &[f32]) -> Result<()> {
        if theta.len() != self.numel() {
            candle_core::bail!(
                "flat vector has {} values, parameters need {}",
                theta.len(),
                self.numel()
            );
        }
        let mut at = 0;
        for v in &self.vars {
            let n = v.elem_count();
            let t = Tensor::from_slice(&theta[at..at + n], v.shape(), &Device::Cpu)?;
            v.set(&t)?;
            at += n;
        }
        Ok(())
    }

    /// Gradients of all parameters, flattened in the same order (zero where a parameter got none).
    pub fn flat_grad(&self, grads: &GradStore) -> Result<Vec<f32>> {
        let mut out = Vec::with_capacity(self.numel());
        for v in &self.vars {
            match grads.get(v.as_tensor()) {
                Some(g) => out.extend(g.flatten_all()?.to_vec1::<f32>()?),
                None => out.extend(std::iter::repeat_n(0f32, v.elem_count())),
            }
        }
        Ok(out)
    }

    /// Polyak averaging into `self` (the target): theta_targ <- polyak theta_targ + (1 - polyak) theta,
    /// in place, one pass over each parameter.
    pub fn polyak_from(&self, source: &ParamSet, polyak: f64) -> Result<()> {
        self.check_same_layout(source)?;
        let op = Polyak {
            keep: polyak as f32,
            take: (1.0 - polyak) as f32,
        };
        for (t, s) in self.vars.iter().zip(&source.vars) {
            t.as_tensor().inplace_op2(s.as_tensor(), &op)?;
        }
        Ok(())
    }

    /// Copy every value of `source` (same layout) into `self`.
    pub fn copy_from(&self, source: &ParamSet) -> Result<()> {
        self.check_same_layout(source)?;
        for (t, s) in self.vars.iter().zip(&source.vars) {
            t.set(s.as_tensor())?;
        }
        Ok(())
    }

    fn check_same_layout(&self, other: &ParamSet) -> Result<()> {
        let same = self.vars.len() == other.vars.len()
            && self
                .vars
                .iter()
                .zip(&other.vars)
                .all(|(a, b)| a.dims() == b.dims());
        if !same {
            candle_core::bail!(
                "parameter sets of different layouts: {} and {} values",
                self.numel(),
                other.numel()
            );
        }
        Ok(())
    }

    pub fn tensors(&self) -> HashMap<String, Tensor> {
        self.names
            .iter()
            .cloned()
            .zip(self.vars.iter().map(|v| v.as_tensor().clone()))
            .collect()
    }

    /// Save as safetensors.
    pub fn save(&self, path: &Path) -> Result<()> {
        candle_core::safetensors::save(&self.tensors(), path)
    }

    /// Load values saved by [`ParamSet::save`]; every name and shape must match.
    pub fn load(&self, path: &Path) -> std::result::Result<(), String> {
        let map = candle_core::safetensors::load(path, &Device::Cpu)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        for (n, v) in self.names.iter().zip(&self.vars) {
            let t = map.get(n).ok_or_else(|| {
                format!(
                    "{} has no parameter '{n}': the model does not fit",
                    path.display()
                )
            })?;
            if t.dims() != v.dims() {
                return Err(format!(
                    "parameter '{n}' in {} has shape {:?}, the network expects {:?}: the model does not fit",
                    path.display(),
                    t.dims(),
                    v.dims()
                ));
            }
            v.set(t).map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// theta_targ <- keep theta_targ + take theta, written into the target's storage.
struct Polyak {
    keep: f32,
    take: f32,
}

impl candle_core::InplaceOp2 for Polyak {
    fn name(&self) -> &'static str {
        "polyak"
    }

    fn cpu_fwd(
        &self,
        dst: &mut candle_core::CpuStorage,
        dst_l: &candle_core::Layout,
        src: &candle_core::CpuStorage,
        src_l: &candle_core::Layout,
    ) -> Result<()> {
        use candle_core::CpuStorage::F32;
        let (F32(t), F32(s)) = (dst, src) else {
            candle_core::bail!("polyak: parameters must be f32")
        };
        let (Some((ts, te)), Some((ss, se))) =
            (dst_l.contiguous_offsets(), src_l.contiguous_offsets())
        else {
            candle_core::bail!("polyak: parameters must be contiguous")
        };
        if te - ts != se - ss {
            candle_core::bail!(
                "polyak: {} target values, {} source values",
                te - ts,
                se - ss
            );
        }
        for (t, s) in t[ts..te].iter_mut().zip(&s[ss..se]) {
            *t = *t * self.keep + *s * self.take;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(vals: &[f32]) -> ParamSet {
        let mut ps = ParamSet::new();
        ps.add("w", vals[..4].to_vec(), &[2, 2]).unwrap();
        ps.add("b", vals[4..].to_vec(), &[2]).unwrap();
        ps
    }

    #[test]
    fn polyak_and_copy_are_in_place() {
        let src = set(&[1.0, -2.0, 3.0, 0.5, 7.0, -0.25]);
        let targ = set(&[0.0, 4.0, -1.0, 2.0, 1.0, 1.0]);
        let before: Vec<Tensor> = targ.vars().iter().map(|v| v.as_tensor().clone()).collect();
        // The same values as the tensor formula polyak theta_targ + (1 - polyak) theta.
        let want: Vec<f32> = targ
            .vars()
            .iter()
            .zip(src.vars())
            .flat_map(|(t, s)| {
                ((t.as_tensor() * 0.995).unwrap() + (s.as_tensor() * (1.0 - 0.995)).unwrap())
                    .unwrap()
                    .flatten_all()
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap()
            })
            .collect();
        targ.polyak_from(&src, 0.995).unwrap();
        assert_eq!(targ.flat().unwrap(), want);
        // Tensors cloned from the target see the new values: the storage was updated in place.
        assert_eq!(before[1].to_vec1::<f32>().unwrap(), want[4..].to_vec());
        targ.copy_from(&src).unwrap();
        assert_eq!(targ.flat().unwrap(), src.flat().unwrap());
        src.set_flat(&[9.0; 6]).unwrap();
        assert_eq!(targ.flat().unwrap()[0], 1.0, "a copy, not shared storage");
        let mut other = ParamSet::new();
        other.add("w", vec![0.0; 6], &[6]).unwrap();
        assert!(targ.polyak_from(&other, 0.5).is_err());
        assert!(targ.copy_from(&other).is_err());
    }
}
