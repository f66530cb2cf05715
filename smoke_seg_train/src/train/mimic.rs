//! Feature mimicking (`train --mimic lite0`): ImageNet knowledge for a PIDNet without ImageNet
//! weights of its own. For the first `--mimic-epochs` of a run, PIDNet's backbone (stem,
//! `layer1`..`layer3`) learns to reproduce a frozen ImageNet EfficientNet-Lite encoder's feature
//! maps at output strides 8 and 16, through a 1x1 adapter convolution each, on the run's training
//! draws (training images and smokeless frames, with their crops and augmentation); the loss is
//! the mean over pixels of 1 - cos(adapter(student), teacher), the channel-normalised L2
//! distance. The run then goes on with its own loss (distillation or box supervision) from that
//! start. The adapters live under `mimic.` in the run's state, never in `best.safetensors`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use tch::nn::VarStore;
use tch::{Kind, Tensor};

use crate::effnet::{EfficientNet, CLASSIFIER_KEYS};
use crate::layers::Conv2d;
use crate::net::{Arch, Net};
use crate::train::loss::LossTerms;

/// The output strides whose feature maps are mimicked.
pub const STRIDES: [i64; 2] = [8, 16];

/// The terms the mimic loss reports, one per stride of [`STRIDES`].
pub const TERMS: [&str; 2] = ["mimic8", "mimic16"];

/// Variable-name prefix of the adapters in the run's var store.
pub const PREFIX: &str = "mimic.";

/// `--mimic` settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MimicConfig {
    /// The pretrained encoder: an EfficientNet-Lite variant.
    pub teacher: Arch,
    /// Its ImageNet weights (safetensors of `scripts/convert_effnet.py`).
    pub weights: PathBuf,
    /// Epochs (from the first) that mimic instead of training on the run's own loss.
    pub epochs: usize,
}

/// The frozen teacher encoder and the student's adapters.
pub struct Mimic {
    /// Holds the teacher's weights (no gradient).
    _teacher_vs: VarStore,
    teacher: EfficientNet,
    adapters: Vec<Conv2d>,
    pub epochs: usize,
}

impl Mimic {
    /// Loads the teacher (every encoder weight by name, the classifier left out) and creates
    /// the adapters under `mimic.` in the student's var store `vs` (before its optimiser).
    pub fn new(cfg: &MimicConfig, vs: &VarStore, student: &Net) -> Result<Self> {
        let Arch::Lite(variant) = cfg.teacher else {
            bail!("--mimic takes an EfficientNet-Lite encoder (lite0, lite1, lite2), not {}", cfg.teacher)
        };
        let Some(student_channels) = student.mimic_channels() else {
            bail!(
                "--mimic trains a PIDNet's backbone; {} has ImageNet weights of its own (--pretrained)",
                student.arch()
            )
        };
        let mut teacher_vs = VarStore::new(vs.device());
        let teacher = EfficientNet::new(&teacher_vs.root(), variant, false);
        let report = crate::checkpoint::load_prefixed(&teacher_vs, &cfg.weights, "", &CLASSIFIER_KEYS)
            .with_context(|| format!("loading the --mimic teacher's weights {}", cfg.weights.display()))?;
        eprintln!("mimic teacher EfficientNet-{variant} from {}: {report}", cfg.weights.display());
        teacher_vs.freeze();
        let root = vs.root() / "mimic";
        let adapters = student_channels
            .iter()
            .zip(teacher.channels_for(&STRIDES))
            .zip(STRIDES)
            .map(|((&c_in, c_out), s)| Conv2d::new(&root / format!("adapter{s}"), c_in, c_out, 1, 1, 0, 1, true))
            .collect();
        Ok(Mimic { _teacher_vs: teacher_vs, teacher, adapters, epochs: cfg.epochs })
    }

    /// Whether `epoch` (1-based) mimics.
    pub fn active(&self, epoch: usize) -> bool {
        epoch <= self.epochs
    }

    /// The mimic loss of a batch: per stride, the mean of 1 - cos over the pixels.
    pub fn loss(&self, student: &Net, images: &Tensor) -> LossTerms {
        let targets = tch::no_grad(|| self.teacher.features(images, false, &STRIDES));
        let features = student.mimic_features(images).unwrap_or_default();
        let mut total = Tensor::zeros([], (Kind::Float, images.device()));
        let mut terms = Vec::new();
        for ((f, t), (a, name)) in features.iter().zip(&targets).zip(self.adapters.iter().zip(TERMS)) {
            let t = t.to_kind(Kind::Float);
            let s = a.forward(f).to_kind(Kind::Float);
            // TensorFlow-"same" padding can leave the teacher a row or column larger.
            let (h, w) = (s.size()[2].min(t.size()[2]), s.size()[3].min(t.size()[3]));
            let (s, t) = (s.narrow(2, 0, h).narrow(3, 0, w), t.narrow(2, 0, h).narrow(3, 0, w));
            let cos = Tensor::cosine_similarity(&s, &t, 1, 1e-6);
            let term = cos.neg().g_add_scalar(1.0).mean(Kind::Float);
            total += &term;
            terms.push((name, term));
        }
        LossTerms { total, terms }
    }
}
