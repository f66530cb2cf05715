//! The model contract: what makes an ONNX file a smoke_seg model, written by the exporter, the
//! quantizer and the trainer (`smoke_seg_train`) and read back by [`crate::model`]. The one place
//! for the graph's input and output names and every `smoke_seg.*` metadata key with its type; a
//! new key is a constant in [`key`] and a row of [`KEYS`] (and a field of [`ModelMeta`] when the
//! runtime reads it).

/// The graph's one input: float32 NCHW RGB, `(pixel / 255 - mean) / std`.
pub const INPUT_NAME: &str = "image";
/// The graph's one output: float32 N x 1 x H x W, the smoke probability.
pub const OUTPUT_NAME: &str = "smoke_prob";
/// The contract's version, in [`key::FORMAT`].
pub const FORMAT_VERSION: &str = "1";

/// The `smoke_seg.*` metadata keys of an exported model (checkpoints carry some of them too).
pub mod key {
    pub const FORMAT: &str = "smoke_seg.format";
    pub const VARIANT: &str = "smoke_seg.variant";
    pub const INPUT: &str = "smoke_seg.input";
    pub const OUTPUT: &str = "smoke_seg.output";
    pub const MEAN: &str = "smoke_seg.mean";
    pub const STD: &str = "smoke_seg.std";
    pub const THRESHOLD: &str = "smoke_seg.threshold";
    pub const SIZE_MULTIPLE: &str = "smoke_seg.size_multiple";
    pub const PRECISION: &str = "smoke_seg.precision";
    pub const TRAINING_DATA: &str = "smoke_seg.training_data";
    pub const TRAINED: &str = "smoke_seg.trained";
    pub const EPOCH: &str = "smoke_seg.epoch";
    pub const SEED: &str = "smoke_seg.seed";
    pub const CALIBRATION: &str = "smoke_seg.calibration";
    /// An int8 model's weight levels: [`super::INT8_WEIGHTS_FULL`] or [`super::INT8_WEIGHTS_7BIT`].
    pub const INT8_WEIGHTS: &str = "smoke_seg.int8_weights";
}

/// [`key::INT8_WEIGHTS`]: -127..127.
pub const INT8_WEIGHTS_FULL: &str = "full";
/// [`key::INT8_WEIGHTS`]: -63..63, what x86 CPUs without VNNI need.
pub const INT8_WEIGHTS_7BIT: &str = "7-bit";
/// The precisions [`key::PRECISION`] names.
pub const PRECISIONS: [&str; 3] = ["fp32", "fp16", "int8"];

/// The type of a key's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueType {
    /// Free text.
    Text,
    /// Three comma-separated numbers (per-channel RGB).
    Triplet,
    /// A number in 0..=1.
    Probability,
    /// A whole number of at least 1.
    Positive,
    /// One of [`PRECISIONS`].
    Precision,
    /// [`INT8_WEIGHTS_FULL`] or [`INT8_WEIGHTS_7BIT`].
    WeightLevels,
}

/// Each key, its value's type and whether a model without it is refused.
pub const KEYS: [(&str, ValueType, bool); 15] = [
    (key::FORMAT, ValueType::Text, false),
    (key::VARIANT, ValueType::Text, true),
    (key::INPUT, ValueType::Text, false),
    (key::OUTPUT, ValueType::Text, false),
    (key::MEAN, ValueType::Triplet, true),
    (key::STD, ValueType::Triplet, true),
    (key::THRESHOLD, ValueType::Probability, true),
    (key::SIZE_MULTIPLE, ValueType::Positive, true),
    (key::PRECISION, ValueType::Precision, true),
    (key::TRAINING_DATA, ValueType::Text, false),
    (key::TRAINED, ValueType::Text, false),
    (key::EPOCH, ValueType::Positive, false),
    (key::SEED, ValueType::Text, false),
    (key::CALIBRATION, ValueType::Text, false),
    (key::INT8_WEIGHTS, ValueType::WeightLevels, false),
];

/// A key missing or its value malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("metadata {key} {problem}")]
pub struct MetaError {
    pub key: &'static str,
    pub problem: String,
}

/// What the runtime reads of a model's metadata, checked against [`KEYS`].
#[derive(Clone, Debug, PartialEq)]
pub struct ModelMeta {
    pub variant: String,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    pub threshold: f32,
    pub size_multiple: usize,
    pub precision: String,
    pub training_data: String,
    pub trained: String,
    pub int8_weights: Option<String>,
}

impl ModelMeta {
    /// Reads and checks every key of [`KEYS`] through `get` (a model's metadata lookup): a
    /// required key missing, or any key's value not of its type, is refused naming the key.
    pub fn parse(get: impl Fn(&str) -> Option<String>) -> Result<Self, MetaError> {
        for (name, ty, required) in KEYS {
            match get(name) {
                Some(v) => check(name, ty, &v)?,
                None if required => return Err(MetaError { key: name, problem: "is missing".into() }),
                None => {}
            }
        }
        let text = |k: &str| get(k).unwrap_or_default().trim().to_string();
        Ok(ModelMeta {
            variant: text(key::VARIANT),
            mean: parse_triplet(&text(key::MEAN)).unwrap_or_default(),
            std: parse_triplet(&text(key::STD)).unwrap_or_default(),
            threshold: text(key::THRESHOLD).trim().parse().unwrap_or_default(),
            size_multiple: text(key::SIZE_MULTIPLE).trim().parse().unwrap_or(1),
            precision: text(key::PRECISION),
            training_data: text(key::TRAINING_DATA),
            trained: text(key::TRAINED),
            int8_weights: get(key::INT8_WEIGHTS),
        })
    }
}

/// Refuses a value that is not of its key's type.
fn check(name: &'static str, ty: ValueType, value: &str) -> Result<(), MetaError> {
    let bad = |what: &str| Err(MetaError { key: name, problem: format!("is {value:?}, not {what}") });
    let v = value.trim();
    match ty {
        ValueType::Text => Ok(()),
        ValueType::Triplet if parse_triplet(v).is_some() => Ok(()),
        ValueType::Triplet => bad("three comma-separated numbers"),
        ValueType::Probability if v.parse::<f32>().is_ok_and(|t| (0.0..=1.0).contains(&t)) => Ok(()),
        ValueType::Probability => bad("a number in 0..1"),
        ValueType::Positive if v.parse::<usize>().is_ok_and(|m| m > 0) => Ok(()),
        ValueType::Positive => bad("a whole number of at least 1"),
        ValueType::Precision if PRECISIONS.contains(&v) => Ok(()),
        ValueType::Precision => bad(&format!("one of {}", PRECISIONS.join(", "))),
        ValueType::WeightLevels if [INT8_WEIGHTS_FULL, INT8_WEIGHTS_7BIT].contains(&v) => Ok(()),
        ValueType::WeightLevels => bad(&format!("{INT8_WEIGHTS_FULL} or {INT8_WEIGHTS_7BIT}")),
    }
}

/// Three comma-separated finite numbers.
pub fn parse_triplet(s: &str) -> Option<[f32; 3]> {
    let v: Vec<f32> =
        s.split(',').map(|x| x.trim().parse().ok().filter(|f: &f32| f.is_finite())).collect::<Option<_>>()?;
    v.try_into().ok()
}

/// The comma-separated form [`parse_triplet`] reads.
pub fn format_triplet(v: &[f32; 3]) -> String {
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn good() -> HashMap<&'static str, &'static str> {
        HashMap::from([
            (key::VARIANT, "lite0"),
            (key::MEAN, "0.485,0.456,0.406"),
            (key::STD, "0.229,0.224,0.225"),
            (key::THRESHOLD, "0.5"),
            (key::SIZE_MULTIPLE, "32"),
            (key::PRECISION, "int8"),
            (key::INT8_WEIGHTS, INT8_WEIGHTS_7BIT),
        ])
    }

    fn parse(m: &HashMap<&'static str, &'static str>) -> Result<ModelMeta, MetaError> {
        ModelMeta::parse(|k| m.get(k).map(|v| v.to_string()))
    }

    #[test]
    fn a_complete_model_reads_back() {
        let meta = parse(&good()).expect("complete");
        assert_eq!((meta.threshold, meta.size_multiple, meta.precision.as_str()), (0.5, 32, "int8"));
        assert_eq!(meta.mean, [0.485, 0.456, 0.406]);
        assert_eq!(parse_triplet(&format_triplet(&meta.std)), Some(meta.std));
    }

    #[test]
    fn a_missing_or_malformed_key_is_refused_by_name() {
        for (k, v) in [
            (key::THRESHOLD, Some("high")),
            (key::THRESHOLD, Some("1.5")),
            (key::THRESHOLD, None),
            (key::SIZE_MULTIPLE, Some("0")),
            (key::SIZE_MULTIPLE, Some("eight")),
            (key::SIZE_MULTIPLE, None),
            (key::PRECISION, Some("int4")),
            (key::MEAN, Some("0.5,0.5")),
            (key::STD, Some("a,b,c")),
            (key::VARIANT, None),
            (key::INT8_WEIGHTS, Some("6-bit")),
            (key::EPOCH, Some("-1")),
        ] {
            let mut m = good();
            match v {
                Some(v) => m.insert(k, v),
                None => m.remove(k),
            };
            let e = parse(&m).expect_err(k);
            assert_eq!(e.key, k, "{e}");
            assert!(e.to_string().contains(k), "{e}");
        }
    }

    #[test]
    fn every_key_is_listed_once() {
        let mut names: Vec<&str> = KEYS.iter().map(|(k, _, _)| *k).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), KEYS.len());
        assert!(names.iter().all(|k| k.starts_with("smoke_seg.")));
    }
}
