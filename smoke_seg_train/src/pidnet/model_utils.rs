//! The reference's `models/model_utils.py` parts: BasicBlock, Bottleneck, segmenthead, PagFM,
//! PAPPM, DAPPM, Light_Bag and Bag. Field names are the reference's attribute names, so the tch
//! variable paths equal its state_dict keys.

use tch::nn::Path;
use tch::Tensor;

use crate::graph::{Graph, OnnxResult};
use crate::layers::{conv_bn_seq, upsample, BatchNorm2d, BnReluConv, Conv2d, ConvBn};

/// A residual block's optional `downsample`: `Sequential(Conv2d 1x1 stride s, BatchNorm2d)`.
fn downsample(p: &Path, c_in: i64, c_out: i64, stride: i64) -> Option<ConvBn> {
    (stride != 1 || c_in != c_out).then(|| conv_bn_seq(&(p / "downsample"), c_in, c_out, 1, stride, 0))
}

/// `BasicBlock` (expansion 1): conv3x3-bn-relu-conv3x3-bn, plus the residual, then ReLU unless
/// `no_relu`.
#[derive(Debug)]
pub struct BasicBlock {
    pub conv1: ConvBn,
    pub conv2: ConvBn,
    pub downsample: Option<ConvBn>,
    pub no_relu: bool,
}

impl BasicBlock {
    pub const EXPANSION: i64 = 1;

    pub fn new(p: &Path, inplanes: i64, planes: i64, stride: i64, no_relu: bool) -> Self {
        BasicBlock {
            conv1: ConvBn {
                conv: Conv2d::no_bias(p / "conv1", inplanes, planes, 3, stride, 1),
                bn: BatchNorm2d::new(p / "bn1", planes),
            },
            conv2: ConvBn {
                conv: Conv2d::no_bias(p / "conv2", planes, planes, 3, 1, 1),
                bn: BatchNorm2d::new(p / "bn2", planes),
            },
            downsample: downsample(p, inplanes, planes * Self::EXPANSION, stride),
            no_relu,
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let out = self.conv1.forward(x, train).relu();
        let out = self.conv2.forward(&out, train);
        let residual = match &self.downsample {
            Some(d) => d.forward(x, train),
            None => x.shallow_clone(),
        };
        let out = out + residual;
        if self.no_relu {
            out
        } else {
            out.relu()
        }
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let out = self.conv1.onnx(g, x)?;
        let out = g.relu(&out);
        let out = self.conv2.onnx(g, &out)?;
        let residual = match &self.downsample {
            Some(d) => d.onnx(g, x)?,
            None => x.to_string(),
        };
        let out = g.add(&out, &residual);
        Ok(if self.no_relu { out } else { g.relu(&out) })
    }
}

/// `Bottleneck` (expansion 2): 1x1 reduce, 3x3 (strided), 1x1 expand, plus the residual; no
/// final ReLU by default.
#[derive(Debug)]
pub struct Bottleneck {
    pub conv1: ConvBn,
    pub conv2: ConvBn,
    pub conv3: ConvBn,
    pub downsample: Option<ConvBn>,
    pub no_relu: bool,
}

impl Bottleneck {
    pub const EXPANSION: i64 = 2;

    pub fn new(p: &Path, inplanes: i64, planes: i64, stride: i64, no_relu: bool) -> Self {
        Bottleneck {
            conv1: ConvBn {
                conv: Conv2d::no_bias(p / "conv1", inplanes, planes, 1, 1, 0),
                bn: BatchNorm2d::new(p / "bn1", planes),
            },
            conv2: ConvBn {
                conv: Conv2d::no_bias(p / "conv2", planes, planes, 3, stride, 1),
                bn: BatchNorm2d::new(p / "bn2", planes),
            },
            conv3: ConvBn {
                conv: Conv2d::no_bias(p / "conv3", planes, planes * Self::EXPANSION, 1, 1, 0),
                bn: BatchNorm2d::new(p / "bn3", planes * Self::EXPANSION),
            },
            downsample: downsample(p, inplanes, planes * Self::EXPANSION, stride),
            no_relu,
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let out = self.conv1.forward(x, train).relu();
        let out = self.conv2.forward(&out, train).relu();
        let out = self.conv3.forward(&out, train);
        let residual = match &self.downsample {
            Some(d) => d.forward(x, train),
            None => x.shallow_clone(),
        };
        let out = out + residual;
        if self.no_relu {
            out
        } else {
            out.relu()
        }
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let out = self.conv1.onnx(g, x)?;
        let out = g.relu(&out);
        let out = self.conv2.onnx(g, &out)?;
        let out = g.relu(&out);
        let out = self.conv3.onnx(g, &out)?;
        let residual = match &self.downsample {
            Some(d) => d.onnx(g, x)?,
            None => x.to_string(),
        };
        let out = g.add(&out, &residual);
        Ok(if self.no_relu { out } else { g.relu(&out) })
    }
}

/// `segmenthead`: BN, ReLU, conv3x3, BN, ReLU, conv1x1 with bias. Output at its input's
/// resolution (the reference's `scale_factor` is unused by PIDNet).
#[derive(Debug)]
pub struct SegmentHead {
    pub bn1: BatchNorm2d,
    pub conv1: Conv2d,
    pub bn2: BatchNorm2d,
    pub conv2: Conv2d,
}

impl SegmentHead {
    pub fn new(p: &Path, inplanes: i64, interplanes: i64, outplanes: i64) -> Self {
        SegmentHead {
            bn1: BatchNorm2d::new(p / "bn1", inplanes),
            conv1: Conv2d::no_bias(p / "conv1", inplanes, interplanes, 3, 1, 1),
            bn2: BatchNorm2d::new(p / "bn2", interplanes),
            conv2: Conv2d::new(p / "conv2", interplanes, outplanes, 1, 1, 0, 1, true),
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let x = self.conv1.forward(&self.bn1.forward(x, train).relu());
        self.conv2.forward(&self.bn2.forward(&x, train).relu())
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let y = self.bn1.onnx(g, x)?;
        let y = g.relu(&y);
        let y = self.conv1.onnx(g, &y)?;
        let y = self.bn2.onnx(g, &y)?;
        let y = g.relu(&y);
        self.conv2.onnx(g, &y)
    }
}

/// `PagFM` (pixel-attention-guided fusion, `after_relu = False`, `with_channel = False`):
/// `sigma = sigmoid(sum_c(f_x(x) * up(f_y(y))))`, `out = (1 - sigma) * x + sigma * up(y)`.
#[derive(Debug)]
pub struct PagFM {
    pub f_x: ConvBn,
    pub f_y: ConvBn,
}

impl PagFM {
    pub fn new(p: &Path, in_channels: i64, mid_channels: i64) -> Self {
        PagFM {
            f_x: conv_bn_seq(&(p / "f_x"), in_channels, mid_channels, 1, 1, 0),
            f_y: conv_bn_seq(&(p / "f_y"), in_channels, mid_channels, 1, 1, 0),
        }
    }

    pub fn forward(&self, x: &Tensor, y: &Tensor, train: bool) -> Tensor {
        let (h, w) = (x.size()[2], x.size()[3]);
        let y_q = upsample(&self.f_y.forward(y, train), h, w);
        let x_k = self.f_x.forward(x, train);
        let sim_map = (x_k * y_q).sum_dim_intlist(1, true, None).sigmoid();
        let y = upsample(y, h, w);
        (1.0 - &sim_map) * x + sim_map * y
    }

    pub fn onnx(&self, g: &mut Graph, x: &str, y: &str) -> OnnxResult<String> {
        let y_q = self.f_y.onnx(g, y)?;
        let y_q = g.resize_like(&y_q, x);
        let x_k = self.f_x.onnx(g, x)?;
        let prod = g.mul(&x_k, &y_q);
        let sum = g.reduce_sum_channels(&prod);
        let sim_map = g.sigmoid(&sum);
        let y_up = g.resize_like(y, x);
        Ok(g.gate(&sim_map, x, &y_up))
    }
}

/// One pooled scale of PAPPM/DAPPM: `Sequential(pool, BN, ReLU, Conv1x1)` (names `.1` and
/// `.3`; the pool has no parameters). `kernel = 0` means global (adaptive 1x1) pooling.
#[derive(Debug)]
pub struct PoolScale {
    pub kernel: i64,
    pub stride: i64,
    pub bn: BatchNorm2d,
    pub conv: Conv2d,
}

impl PoolScale {
    fn new(p: &Path, kernel: i64, stride: i64, inplanes: i64, branch_planes: i64) -> Self {
        PoolScale {
            kernel,
            stride,
            bn: BatchNorm2d::new(p / "1", inplanes),
            conv: Conv2d::no_bias(p / "3", inplanes, branch_planes, 1, 1, 0),
        }
    }

    /// The reference's five scales: avg pools 5/2, 9/4, 17/8 (padding k/2) and a global pool.
    fn scales(p: &Path, inplanes: i64, branch_planes: i64) -> [PoolScale; 4] {
        [
            PoolScale::new(&(p / "scale1"), 5, 2, inplanes, branch_planes),
            PoolScale::new(&(p / "scale2"), 9, 4, inplanes, branch_planes),
            PoolScale::new(&(p / "scale3"), 17, 8, inplanes, branch_planes),
            PoolScale::new(&(p / "scale4"), 0, 0, inplanes, branch_planes),
        ]
    }

    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let pooled = if self.kernel == 0 {
            x.adaptive_avg_pool2d([1, 1])
        } else {
            x.avg_pool2d([self.kernel], [self.stride], [self.kernel / 2], false, true, None)
        };
        self.conv.forward(&self.bn.forward(&pooled, train).relu())
    }

    fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let pooled = if self.kernel == 0 {
            g.global_avg_pool(x)
        } else {
            g.avg_pool(x, self.kernel, self.stride, self.kernel / 2)
        };
        let y = self.bn.onnx(g, &pooled)?;
        let y = g.relu(&y);
        self.conv.onnx(g, &y)
    }
}

/// `PAPPM` (parallel aggregation pyramid pooling, PIDNet-S/M).
#[derive(Debug)]
pub struct Pappm {
    pub scales: [PoolScale; 4],
    pub scale0: BnReluConv,
    pub scale_process: BnReluConv,
    pub compression: BnReluConv,
    pub shortcut: BnReluConv,
}

impl Pappm {
    pub fn new(p: &Path, inplanes: i64, branch_planes: i64, outplanes: i64) -> Self {
        Pappm {
            scales: PoolScale::scales(p, inplanes, branch_planes),
            scale0: BnReluConv::new(&(p / "scale0"), inplanes, branch_planes, 1, 0, 1),
            scale_process: BnReluConv::new(&(p / "scale_process"), branch_planes * 4, branch_planes * 4, 3, 1, 4),
            compression: BnReluConv::new(&(p / "compression"), branch_planes * 5, outplanes, 1, 0, 1),
            shortcut: BnReluConv::new(&(p / "shortcut"), inplanes, outplanes, 1, 0, 1),
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let (h, w) = (x.size()[2], x.size()[3]);
        let x_ = self.scale0.forward(x, train);
        let scale_list: Vec<Tensor> = self.scales.iter().map(|s| upsample(&s.forward(x, train), h, w) + &x_).collect();
        let scale_out = self.scale_process.forward(&Tensor::cat(&scale_list, 1), train);
        self.compression.forward(&Tensor::cat(&[x_, scale_out], 1), train) + self.shortcut.forward(x, train)
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let x_ = self.scale0.onnx(g, x)?;
        let mut scale_list = Vec::with_capacity(4);
        for s in &self.scales {
            let y = s.onnx(g, x)?;
            let y = g.resize_like(&y, x);
            scale_list.push(g.add(&y, &x_));
        }
        let cat = g.concat(&scale_list);
        let scale_out = self.scale_process.onnx(g, &cat)?;
        let cat = g.concat(&[x_, scale_out]);
        let comp = self.compression.onnx(g, &cat)?;
        let short = self.shortcut.onnx(g, x)?;
        Ok(g.add(&comp, &short))
    }
}

/// `DAPPM` (deep aggregation pyramid pooling, PIDNet-L): each scale is refined by a 3x3
/// `processN` after adding the previous one.
#[derive(Debug)]
pub struct Dappm {
    pub scales: [PoolScale; 4],
    pub scale0: BnReluConv,
    pub process: [BnReluConv; 4],
    pub compression: BnReluConv,
    pub shortcut: BnReluConv,
}

impl Dappm {
    pub fn new(p: &Path, inplanes: i64, branch_planes: i64, outplanes: i64) -> Self {
        let process = |i: usize| BnReluConv::new(&(p / format!("process{i}")), branch_planes, branch_planes, 3, 1, 1);
        Dappm {
            scales: PoolScale::scales(p, inplanes, branch_planes),
            scale0: BnReluConv::new(&(p / "scale0"), inplanes, branch_planes, 1, 0, 1),
            process: [process(1), process(2), process(3), process(4)],
            compression: BnReluConv::new(&(p / "compression"), branch_planes * 5, outplanes, 1, 0, 1),
            shortcut: BnReluConv::new(&(p / "shortcut"), inplanes, outplanes, 1, 0, 1),
        }
    }

    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let (h, w) = (x.size()[2], x.size()[3]);
        let mut x_list = vec![self.scale0.forward(x, train)];
        for (s, process) in self.scales.iter().zip(&self.process) {
            let prev = x_list.last().map(Tensor::shallow_clone).unwrap_or_else(|| x.shallow_clone());
            x_list.push(process.forward(&(upsample(&s.forward(x, train), h, w) + prev), train));
        }
        self.compression.forward(&Tensor::cat(&x_list, 1), train) + self.shortcut.forward(x, train)
    }

    pub fn onnx(&self, g: &mut Graph, x: &str) -> OnnxResult<String> {
        let mut x_list = vec![self.scale0.onnx(g, x)?];
        for (s, process) in self.scales.iter().zip(&self.process) {
            let y = s.onnx(g, x)?;
            let y = g.resize_like(&y, x);
            let prev = x_list.last().cloned().unwrap_or_else(|| x.to_string());
            let sum = g.add(&y, &prev);
            x_list.push(process.onnx(g, &sum)?);
        }
        let cat = g.concat(&x_list);
        let comp = self.compression.onnx(g, &cat)?;
        let short = self.shortcut.onnx(g, x)?;
        Ok(g.add(&comp, &short))
    }
}

/// `Light_Bag` (PIDNet-S/M): `conv_p((1 - sigmoid(d)) * i + p) + conv_i(i + sigmoid(d) * p)`.
#[derive(Debug)]
pub struct LightBag {
    pub conv_p: ConvBn,
    pub conv_i: ConvBn,
}

impl LightBag {
    pub fn new(p: &Path, in_channels: i64, out_channels: i64) -> Self {
        LightBag {
            conv_p: conv_bn_seq(&(p / "conv_p"), in_channels, out_channels, 1, 1, 0),
            conv_i: conv_bn_seq(&(p / "conv_i"), in_channels, out_channels, 1, 1, 0),
        }
    }

    pub fn forward(&self, p: &Tensor, i: &Tensor, d: &Tensor, train: bool) -> Tensor {
        let edge_att = d.sigmoid();
        let p_add = self.conv_p.forward(&((1.0 - &edge_att) * i + p), train);
        let i_add = self.conv_i.forward(&(i + edge_att * p), train);
        p_add + i_add
    }

    pub fn onnx(&self, g: &mut Graph, p: &str, i: &str, d: &str) -> OnnxResult<String> {
        let edge_att = g.sigmoid(d);
        let one_minus = g.one_minus(&edge_att);
        let t = g.mul(&one_minus, i);
        let t = g.add(&t, p);
        let p_add = self.conv_p.onnx(g, &t)?;
        let t = g.mul(&edge_att, p);
        let t = g.add(i, &t);
        let i_add = self.conv_i.onnx(g, &t)?;
        Ok(g.add(&p_add, &i_add))
    }
}

/// `Bag` (PIDNet-L): `conv(sigmoid(d) * p + (1 - sigmoid(d)) * i)` with a BN-ReLU-conv3x3.
#[derive(Debug)]
pub struct Bag {
    pub conv: BnReluConv,
}

impl Bag {
    pub fn new(p: &Path, in_channels: i64, out_channels: i64) -> Self {
        Bag { conv: BnReluConv::new(&(p / "conv"), in_channels, out_channels, 3, 1, 1) }
    }

    pub fn forward(&self, p: &Tensor, i: &Tensor, d: &Tensor, train: bool) -> Tensor {
        let edge_att = d.sigmoid();
        self.conv.forward(&(&edge_att * p + (1.0 - edge_att) * i), train)
    }

    pub fn onnx(&self, g: &mut Graph, p: &str, i: &str, d: &str) -> OnnxResult<String> {
        let edge_att = g.sigmoid(d);
        // edge_att * p + (1 - edge_att) * i  ==  gate(edge_att, i, p)
        let fused = g.gate(&edge_att, i, p);
        self.conv.onnx(g, &fused)
    }
}
