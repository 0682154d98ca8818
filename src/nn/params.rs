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
            candle_core::bail!("flat vector has {} values, parameters need {}", theta.len(), self.numel());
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

    /// Polyak averaging into `self` (the target): theta_targ <- polyak theta_targ + (1 - polyak) theta.
    pub fn polyak_from(&self, source: &ParamSet, polyak: f64) -> Result<()> {
        for (t, s) in self.vars.iter().zip(&source.vars) {
            let mixed = ((t.as_tensor() * polyak)? + (s.as_tensor() * (1.0 - polyak))?)?;
            t.set(&mixed)?;
        }
        Ok(())
    }

    /// Copy every value of `source` (same layout) into `self`.
    pub fn copy_from(&self, source: &ParamSet) -> Result<()> {
        for (t, s) in self.vars.iter().zip(&source.vars) {
            t.set(&s.as_tensor().copy()?)?;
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
            let t = map
                .get(n)
                .ok_or_else(|| format!("{} has no parameter '{n}': the model does not fit", path.display()))?;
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
