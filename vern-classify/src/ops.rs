//! The operations candle lacks or runs slowly for MobileNetV3: a depthwise convolution with
//! its backward pass (candle runs a grouped convolution as one convolution per group), a
//! 1 x 1 convolution as one matrix product, a dense k x k convolution (the stem) as
//! im2col and one matrix product, and the hard activations.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::error::Result;

/// `true` when the CPU has AVX2 and FMA (detected once, then cached by the standard library).
#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// `x * relu6(x + 3) / 6`, one pass forward and one backward on the CPU.
pub(crate) fn hard_swish(x: &Tensor) -> Result<Tensor> {
    if x.device().is_cpu() && x.dtype() == candle_core::DType::F32 {
        Ok(x.apply_op1(Hard::Swish)?)
    } else {
        Ok((x * ((x + 3.0)?.clamp(0f32, 6f32)? / 6.0)?)?)
    }
}

/// `relu6(x + 3) / 6`, one pass forward and one backward on the CPU.
pub(crate) fn hard_sigmoid(x: &Tensor) -> Result<Tensor> {
    if x.device().is_cpu() && x.dtype() == candle_core::DType::F32 {
        Ok(x.apply_op1(Hard::Sigmoid)?)
    } else {
        Ok(((x + 3.0)?.clamp(0f32, 6f32)? / 6.0)?)
    }
}

/// The hard activations as fused elementwise operations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Hard {
    Swish,
    Sigmoid,
}

impl Hard {
    #[inline]
    fn value(self, x: f32) -> f32 {
        let s = (x + 3.0).clamp(0.0, 6.0) / 6.0;
        match self {
            Hard::Swish => x * s,
            Hard::Sigmoid => s,
        }
    }

    /// The derivative (PyTorch's choice at the kinks: the inner piece's).
    #[inline]
    fn slope(self, x: f32) -> f32 {
        match self {
            Hard::Swish if x < -3.0 => 0.0,
            Hard::Swish if x > 3.0 => 1.0,
            Hard::Swish => (2.0 * x + 3.0) / 6.0,
            Hard::Sigmoid if x > -3.0 && x < 3.0 => 1.0 / 6.0,
            Hard::Sigmoid => 0.0,
        }
    }
}

impl candle_core::CustomOp1 for Hard {
    fn name(&self) -> &'static str {
        match self {
            Hard::Swish => "hard-swish",
            Hard::Sigmoid => "hard-sigmoid",
        }
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = contiguous(s, l)?;
        let mut out = vec![0f32; x.len()];
        out.par_chunks_mut(4096)
            .zip(x.par_chunks(4096))
            .for_each(|(o, x)| {
                for (o, &x) in o.iter_mut().zip(x) {
                    *o = self.value(x);
                }
            });
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(
            x.contiguous()?
                .apply_op2_no_bwd(&grad.contiguous()?, &HardGrad(*self))?,
        ))
    }
}

/// `grad * f'(x)` of a hard activation.
struct HardGrad(Hard);

impl CustomOp2 for HardGrad {
    fn name(&self) -> &'static str {
        "hard-activation-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, g) = (contiguous(s1, l1)?, contiguous(s2, l2)?);
        let mut out = vec![0f32; x.len()];
        out.par_chunks_mut(4096)
            .zip(x.par_chunks(4096).zip(g.par_chunks(4096)))
            .for_each(|(o, (x, g))| {
                for ((o, &x), &g) in o.iter_mut().zip(x).zip(g) {
                    *o = g * self.0.slope(x);
                }
            });
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// A 1 x 1 convolution of `x` (`[N, C, H, W]`) by `w` (`[O, C, 1, 1]`) as matrix products.
///
/// For training (`one_product`), the batch goes through one product `[O, C] x [C, N HW]`
/// (two transposing copies), whose backward is one product too; a product a batch item
/// would sum N gradients of `W` in candle's slow strided reduction (training steps 25-30 %
/// faster). For inference the copies cost more than they save (frames about 20 % slower),
/// so it runs one product a batch item.
pub(crate) fn pointwise_conv(x: &Tensor, w: &Tensor, one_product: bool) -> Result<Tensor> {
    let (n, c, h, wd) = x.dims4()?;
    let o = w.dim(0)?;
    let w2 = w.reshape((o, c))?;
    if n == 1 {
        let y = w2.matmul(&x.reshape((c, h * wd))?)?;
        return Ok(y.reshape((1, o, h, wd))?);
    }
    if !one_product {
        let x3 = x.reshape((n, c, h * wd))?;
        let y = w2.broadcast_left(n)?.matmul(&x3.contiguous()?)?;
        return Ok(y.reshape((n, o, h, wd))?);
    }
    // One product over the whole batch: [O, C] x [C, N * HW]. Its backward is then one
    // product too, where a batched product would sum N gradients of W afterwards.
    let xc = x.reshape((n, c, h * wd))?.transpose(0, 1)?.contiguous()?;
    let y = w2.matmul(&xc.reshape((c, n * h * wd))?)?;
    let y = y.reshape((o, n, h * wd))?.transpose(0, 1)?.contiguous()?;
    Ok(y.reshape((n, o, h, wd))?)
}

/// A dense convolution (`groups` 1): `x` `[N, C, H, W]`, `w` `[O, C, k, k]`, zero padding
/// `pad`, stride `stride`. On the CPU it is im2col (one custom operation with its backward)
/// and one matrix product a batch item, which runs in `gemm`'s vectorised kernels where
/// candle's direct convolution loops over the 27 taps of the stem; on other devices it is
/// candle's convolution.
pub(crate) fn dense_conv2d(x: &Tensor, w: &Tensor, stride: usize, pad: usize) -> Result<Tensor> {
    if !(x.device().is_cpu() && x.dtype() == candle_core::DType::F32) {
        return Ok(x.conv2d(w, pad, stride, 1, 1)?);
    }
    let (n, c, h, wd) = x.dims4()?;
    let (o, k) = (w.dim(0)?, w.dim(2)?);
    if w.dims() != [o, c, k, k] || h + 2 * pad < k || wd + 2 * pad < k || !(1..=2).contains(&stride)
    {
        // Let candle report a mismatch in its words, and run strides above 2.
        return Ok(x.conv2d(w, pad, stride, 1, 1)?);
    }
    let (oh, ow) = (
        (h + 2 * pad - k) / stride + 1,
        (wd + 2 * pad - k) / stride + 1,
    );
    let cols = x.contiguous()?.apply_op1(Im2col { k, stride, pad })?;
    let w2 = w.reshape((o, c * k * k))?;
    let y = w2.broadcast_left(n)?.matmul(&cols)?;
    Ok(y.reshape((n, o, oh, ow))?)
}

/// `[N, C, H, W]` to `[N, C k k, OH OW]`: row `(c, ky, kx)` holds, for every output pixel, the
/// input pixel that tap meets (0 in the padding).
#[derive(Clone, Copy, Debug)]
struct Im2col {
    k: usize,
    stride: usize,
    pad: usize,
}

impl Im2col {
    fn geom(&self, n: usize, c: usize, h: usize, w: usize) -> Geom {
        Geom {
            n,
            c,
            h,
            w,
            k: self.k,
            oh: (h + 2 * self.pad - self.k) / self.stride + 1,
            ow: (w + 2 * self.pad - self.k) / self.stride + 1,
            stride: self.stride,
            pad: self.pad,
        }
    }
}

impl CustomOp1 for Im2col {
    fn name(&self) -> &'static str {
        "im2col"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (n, c, h, w) = l.shape().dims4()?;
        let g = self.geom(n, c, h, w);
        let x = contiguous(s, l)?;
        let (k, plane_out) = (g.k, g.oh * g.ow);
        let mut out = vec![0f32; n * c * k * k * plane_out];
        if g.stride > 2 {
            candle_core::bail!("im2col: stride {} (only 1 and 2)", g.stride);
        }
        // A plane a task: its k x k rows, each output row one contiguous copy from the
        // padded, parity-split plane.
        out.par_chunks_mut(k * k * plane_out)
            .enumerate()
            .for_each_init(
                || (Vec::new(), [0; 5]),
                |(input, key), (p, rows)| {
                    let (sub, ww) = split_padded(&g, &x[p * h * w..(p + 1) * h * w], input, key);
                    for (t, o) in rows.chunks_exact_mut(plane_out).enumerate() {
                        let off = tap_offset(&g, sub, ww, t / k, t % k);
                        for (oy, dst) in o.chunks_exact_mut(g.ow).enumerate() {
                            let at = off + oy * ww;
                            dst.copy_from_slice(&input[at..at + g.ow]);
                        }
                    }
                },
            );
        Ok((CpuStorage::F32(out), Shape::from((n, c * k * k, plane_out))))
    }

    fn bwd(&self, x: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let (n, c, h, w) = x.dims4()?;
        let op = Col2im {
            geom: self.geom(n, c, h, w),
        };
        Ok(Some(grad.contiguous()?.apply_op1_no_bwd(&op)?))
    }
}

/// The adjoint of [`Im2col`]: each column entry's gradient added back to its input pixel.
struct Col2im {
    geom: Geom,
}

impl CustomOp1 for Col2im {
    fn name(&self) -> &'static str {
        "col2im"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let g = self.geom;
        let cols = contiguous(s, l)?;
        let (k, plane_in, plane_out) = (g.k, g.h * g.w, g.oh * g.ow);
        let mut dx = vec![0f32; g.n * g.c * plane_in];
        par_planes(&mut dx, plane_in, |p, d| {
            for ky in 0..k {
                let (oy0, oy1) = g.valid(ky, g.h, g.oh);
                for kx in 0..k {
                    let (ox0, ox1) = g.valid(kx, g.w, g.ow);
                    let row = (p * k + ky) * k + kx;
                    let gc = &cols[row * plane_out..(row + 1) * plane_out];
                    for oy in oy0..oy1 {
                        let iy = oy * g.stride + ky - g.pad;
                        for ox in ox0..ox1 {
                            d[iy * g.w + ox * g.stride + kx - g.pad] += gc[oy * g.ow + ox];
                        }
                    }
                }
            }
        });
        Ok((CpuStorage::F32(dx), Shape::from((g.n, g.c, g.h, g.w))))
    }
}

/// A depthwise convolution: `x` `[N, C, H, W]`, `w` `[C, 1, k, k]`, zero padding `pad`,
/// stride `stride`. On the CPU it runs as one custom operation (with its backward pass); on
/// other devices as candle's grouped convolution.
pub(crate) fn depthwise_conv2d(
    x: &Tensor,
    w: &Tensor,
    stride: usize,
    pad: usize,
) -> Result<Tensor> {
    if x.device().is_cpu() && x.dtype() == candle_core::DType::F32 {
        Ok(x.apply_op2(w, Depthwise { stride, pad })?)
    } else {
        let c = x.dim(1)?;
        Ok(x.conv2d(w, pad, stride, 1, c)?)
    }
}

#[derive(Clone, Copy, Debug)]
struct Depthwise {
    stride: usize,
    pad: usize,
}

impl Depthwise {
    /// The forward pass on the CPU, `affine` applied to each output plane where given.
    fn run(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        affine: Option<&Affine>,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let g = Geom::new(l1.dims(), l2.dims(), self.stride, self.pad)?;
        let x = contiguous(s1, l1)?;
        let w = contiguous(s2, l2)?;
        let mut out = vec![0f32; g.n * g.c * g.oh * g.ow];
        depthwise_planes(&g, x, w, &mut out, affine);
        Ok((CpuStorage::F32(out), Shape::from((g.n, g.c, g.oh, g.ow))))
    }
}

/// How many planes of `plane` values one parallel task takes: about 4096 values a task.
fn planes_per_task(plane: usize) -> usize {
    (4096 / plane.max(1)).max(1)
}

/// Runs `f(p, plane_p)` over the planes of `out` in parallel, several small planes a task.
fn par_planes(out: &mut [f32], plane: usize, f: impl Fn(usize, &mut [f32]) + Sync) {
    let per = planes_per_task(plane);
    out.par_chunks_mut(plane * per)
        .enumerate()
        .for_each(|(t, chunk)| {
            for (j, o) in chunk.chunks_mut(plane).enumerate() {
                f(t * per + j, o);
            }
        });
}

/// Geometry of one depthwise convolution.
#[derive(Clone, Copy, Debug)]
struct Geom {
    n: usize,
    c: usize,
    h: usize,
    w: usize,
    k: usize,
    oh: usize,
    ow: usize,
    stride: usize,
    pad: usize,
}

impl Geom {
    fn new(xs: &[usize], ws: &[usize], stride: usize, pad: usize) -> candle_core::Result<Self> {
        if xs.len() != 4 || ws.len() != 4 || ws[1] != 1 || ws[0] != xs[1] || ws[2] != ws[3] {
            candle_core::bail!("depthwise conv: bad shapes {xs:?} and {ws:?}");
        }
        let k = ws[2];
        if xs[2] + 2 * pad < k || xs[3] + 2 * pad < k {
            candle_core::bail!("depthwise conv: input {xs:?} smaller than the kernel {k}");
        }
        Ok(Self {
            n: xs[0],
            c: xs[1],
            h: xs[2],
            w: xs[3],
            k,
            oh: (xs[2] + 2 * pad - k) / stride + 1,
            ow: (xs[3] + 2 * pad - k) / stride + 1,
            stride,
            pad,
        })
    }

    /// The output columns `ow` whose input column `ow * s + kw - pad` lies inside `[0, w)`.
    #[inline]
    fn valid(&self, kx: usize, size: usize, out: usize) -> (usize, usize) {
        // ow * s + kx >= pad  and  ow * s + kx - pad < size
        let lo = if kx >= self.pad {
            0
        } else {
            (self.pad - kx).div_ceil(self.stride)
        };
        let hi = if size + self.pad > kx {
            ((size + self.pad - kx - 1) / self.stride + 1).min(out)
        } else {
            0
        };
        (lo, hi.max(lo))
    }
}

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        _ => candle_core::bail!("depthwise conv: needs contiguous f32 tensors"),
    }
}

/// `out[plane] = sum_{ky,kx} w[c, ky, kx] * x[plane, oy*s + ky - p, ox*s + kx - p]`.
///
/// At stride 1 and 2 the plane is first copied into `scratch` with its zero padding, split by
/// the parity of its rows and columns at stride 2 (four sub-planes), so that for one tap
/// `(ky, kx)` every output is read at one fixed offset from its own index in an output plane
/// as wide as a sub-plane: each tap is then a single multiply-add over the whole plane, long
/// enough to vectorise even for the 7 x 7 planes of the last blocks (a row of 7 would not),
/// at the price of a few columns past `ow` that are computed and dropped.
///
/// Compiled twice: for AVX2 with fused multiply-adds, taken when the CPU has them (checked at
/// run time, so the library still runs on any x86-64), and for the baseline target.
#[allow(unsafe_code)] // the one call of a `target_feature` function, after the CPU check
fn forward_plane(
    g: &Geom,
    x: &[f32],
    w: &[f32],
    out: &mut [f32],
    scratch: &mut Scratch,
    post: Option<(f32, f32, Post)>,
) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        return unsafe { forward_plane_avx2_fma(g, x, w, out, scratch, post) };
    }
    plane_sums::<false>(g, x, w, out, scratch);
    apply_post(out, post);
}

/// [`forward_plane`] for CPUs with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn forward_plane_avx2_fma(
    g: &Geom,
    x: &[f32],
    w: &[f32],
    out: &mut [f32],
    scratch: &mut Scratch,
    post: Option<(f32, f32, Post)>,
) {
    plane_sums::<true>(g, x, w, out, scratch);
    apply_post(out, post);
}

/// Copies the plane `x` of `g` into `input` with its zero padding, at stride 2 split by the
/// parity of its rows and columns into four sub-planes: padded pixel `(r, c)` lies in
/// sub-plane `(r % s, c % s)` at `(r / s, c / s)`. Returns the sub-plane's size and width;
/// `input` runs `k + LANES` values past the last sub-plane, for the reads of dropped columns
/// and of the sums [`plane_sums`] rounds up to whole registers.
///
/// Every plane of one geometry writes the same positions, so the buffer is zeroed only when
/// `key` says it last held another geometry: the padding stays zero between planes.
fn split_padded(g: &Geom, x: &[f32], input: &mut Vec<f32>, key: &mut [usize; 5]) -> (usize, usize) {
    let (s, p) = (g.stride, g.pad);
    let (hh, ww) = ((g.h + 2 * p).div_ceil(s), (g.w + 2 * p).div_ceil(s));
    let sub = hh * ww;
    let geometry = [g.h, g.w, g.k, s, p];
    let len = s * s * sub + g.k + LANES;
    if *key != geometry || input.len() != len {
        input.clear();
        input.resize(len, 0.0);
        *key = geometry;
    }
    // At stride 2, the first column of `x` whose padded column is even, and where the pairs
    // (even, odd) that follow it land in their sub-plane rows.
    let e0 = p % 2;
    let half = (e0 + p) / 2;
    for y in 0..g.h {
        let row = &x[y * g.w..(y + 1) * g.w];
        let r = y + p;
        if s == 1 {
            input[r * ww + p..r * ww + p + g.w].copy_from_slice(row);
        } else {
            let base = (r % 2) * 2 * sub + (r / 2) * ww;
            let (ev, od) = (base + half, base + sub + half);
            if e0 == 1 && g.w > 0 {
                input[od - 1] = row[0];
            }
            let body = &row[e0.min(row.len())..];
            let pairs = body.len() / 2;
            let (a, b) = input.split_at_mut(od);
            for ((e, o), pair) in a[ev..ev + pairs]
                .iter_mut()
                .zip(&mut b[..pairs])
                .zip(body.chunks_exact(2))
            {
                *e = pair[0];
                *o = pair[1];
            }
            if body.len() % 2 == 1 {
                input[ev + pairs] = body[body.len() - 1];
            }
        }
    }
    (sub, ww)
}

/// Where in [`split_padded`]'s buffer tap `(ky, kx)` of output `(0, 0)` reads; output
/// `(oy, ox)` reads `oy * ww + ox` further on.
#[inline]
fn tap_offset(g: &Geom, sub: usize, ww: usize, ky: usize, kx: usize) -> usize {
    let s = g.stride;
    ((ky % s) * s + kx % s) * sub + (ky / s) * ww + kx / s
}

/// [`forward_plane`] over every plane of `x` into `out`, several small planes a task in
/// parallel (one task a 7 x 7 plane costs more than the plane).
fn depthwise_planes(g: &Geom, x: &[f32], w: &[f32], out: &mut [f32], affine: Option<&Affine>) {
    let (plane_in, plane_out, kk) = (g.h * g.w, g.oh * g.ow, g.k * g.k);
    let per = planes_per_task(plane_out);
    out.par_chunks_mut(plane_out * per)
        .enumerate()
        .for_each_init(Scratch::default, |scratch, (t, chunk)| {
            for (j, o) in chunk.chunks_mut(plane_out).enumerate() {
                let p = t * per + j;
                let c = p % g.c;
                let post = affine.map(|a| (a.scale[c], a.shift[c], a.post));
                forward_plane(
                    g,
                    &x[p * plane_in..(p + 1) * plane_in],
                    &w[c * kk..(c + 1) * kk],
                    o,
                    scratch,
                    post,
                );
            }
        });
}

/// Sums a block of [`plane_sums`] keeps in registers: eight AVX2 registers.
const SUM_BLOCK: usize = 64;

/// Values in one AVX2 register.
const LANES: usize = 8;

/// `B` sums from `start` of the wide plane: `d[i] = sum_t w[t] * input[offsets[t] + start + i]`.
#[inline(always)]
fn block_sums<const FMA: bool, const B: usize>(
    start: usize,
    w: &[f32],
    offsets: &[usize],
    input: &[f32],
    d: &mut [f32],
) {
    let mut acc = [0f32; B];
    for (&wv, &off) in w.iter().zip(offsets) {
        let src = &input[off + start..off + start + B];
        for (a, v) in acc.iter_mut().zip(src) {
            *a = if FMA { wv.mul_add(*v, *a) } else { *a + wv * v };
        }
    }
    d.copy_from_slice(&acc);
}

/// Per-task buffers of [`forward_plane`]: the padded, parity-split input and the wide output.
#[derive(Default)]
struct Scratch {
    input: Vec<f32>,
    wide: Vec<f32>,
    /// The geometry (`h, w, k, stride, pad`) `input`'s padding was laid out for.
    key: [usize; 5],
    /// Each tap's read offset into `input`, for the geometry `key`.
    offsets: Vec<usize>,
}

/// `post` (a batch norm's scale and shift and the activation) applied to a plane of sums.
#[inline(always)]
fn apply_post(out: &mut [f32], post: Option<(f32, f32, Post)>) {
    if let Some((k, b, post)) = post {
        affine_in_place(out, k, b, post);
    }
}

/// The sums of [`forward_plane`], before `post`; `FMA` fuses each multiply-add (only where
/// the target has fused multiply-adds in hardware: elsewhere `mul_add` is a slow library
/// call).
#[inline(always)]
fn plane_sums<const FMA: bool>(
    g: &Geom,
    x: &[f32],
    w: &[f32],
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    let (k, p) = (g.k, g.pad);
    let s = g.stride;
    if s > 2 {
        // Any other stride: direct, with bounds (not used by MobileNetV3).
        for oy in 0..g.oh {
            for ox in 0..g.ow {
                let mut acc = 0f32;
                for ky in 0..k {
                    for kx in 0..k {
                        let (iy, ix) = (
                            (oy * s + ky) as isize - p as isize,
                            (ox * s + kx) as isize - p as isize,
                        );
                        if iy >= 0 && ix >= 0 && (iy as usize) < g.h && (ix as usize) < g.w {
                            acc += w[ky * k + kx] * x[iy as usize * g.w + ix as usize];
                        }
                    }
                }
                out[oy * g.ow + ox] = acc;
            }
        }
        return;
    }
    let laid_out_for = scratch.key;
    let (sub, ww) = split_padded(g, x, &mut scratch.input, &mut scratch.key);
    // The sums run to a whole number of registers (the input has the slack for it).
    let n = (g.oh * ww).next_multiple_of(LANES);
    if scratch.key != laid_out_for || scratch.offsets.is_empty() {
        // A new geometry: its taps' read offsets.
        scratch.offsets.clear();
        for ky in 0..k {
            for kx in 0..k {
                scratch.offsets.push(tap_offset(g, sub, ww, ky, kx));
            }
        }
    }
    let (input, offsets, wide) = (&scratch.input, &scratch.offsets, &mut scratch.wide);
    wide.resize(n, 0.0);
    // A block of sums stays in registers through every tap, so that each tap costs one
    // load a value, not a load and a store of the running sums as well: blocks of eight
    // registers, then of one.
    let mut blocks = wide.chunks_exact_mut(SUM_BLOCK);
    for (b, d) in (&mut blocks).enumerate() {
        block_sums::<FMA, SUM_BLOCK>(b * SUM_BLOCK, w, offsets, input, d);
    }
    let tail = blocks.into_remainder();
    let start = n - tail.len();
    for (b, d) in tail.chunks_exact_mut(LANES).enumerate() {
        block_sums::<FMA, LANES>(start + b * LANES, w, offsets, input, d);
    }
    for (o, row) in out.chunks_exact_mut(g.ow).zip(wide.chunks_exact(ww)) {
        o.copy_from_slice(&row[..g.ow]);
    }
}

impl CustomOp2 for Depthwise {
    fn name(&self) -> &'static str {
        "depthwise-conv2d"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        self.run(s1, l1, s2, l2, None)
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let g = Geom::new(x.dims(), w.dims(), self.stride, self.pad)?;
        let xv = x.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let wv = w.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let gv = grad.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let (plane_in, plane_out, kk) = (g.h * g.w, g.oh * g.ow, g.k * g.k);
        // dx: scatter each output's gradient back through the kernel. At stride 1 that is
        // the gradient plane correlated with the kernel turned half a turn, padded by
        // k - 1 - pad: the forward pass's vectorised plane loop.
        let mut dx = vec![0f32; xv.len()];
        if g.stride == 1 && g.pad < g.k {
            let back = Geom {
                h: g.oh,
                w: g.ow,
                oh: g.h,
                ow: g.w,
                pad: g.k - 1 - g.pad,
                ..g
            };
            let turned: Vec<f32> = wv
                .chunks_exact(kk)
                .flat_map(|wk| wk.iter().rev().copied())
                .collect();
            depthwise_planes(&back, &gv, &turned, &mut dx, None);
        } else {
            dx_scatter(&g, &wv, &gv, &mut dx);
        }
        // dw: correlate the input with the output's gradient, per channel over the batch:
        // per tap, one dot product of the padded, parity-split input with the gradient laid
        // out as wide as its sub-planes (zeros in the columns past `ow`).
        let mut dw = vec![0f32; wv.len()];
        dw.par_chunks_mut(kk).enumerate().for_each_init(
            || (Vec::new(), Vec::new(), [0; 5]),
            |(input, wide, key), (c, d)| {
                for n in 0..g.n {
                    let p = n * g.c + c;
                    let (sub, ww) =
                        split_padded(&g, &xv[p * plane_in..(p + 1) * plane_in], input, key);
                    let go = &gv[p * plane_out..(p + 1) * plane_out];
                    // One geometry throughout: the columns past `ow` stay zero.
                    wide.resize(g.oh * ww, 0.0);
                    for (row, src) in wide.chunks_exact_mut(ww).zip(go.chunks_exact(g.ow)) {
                        row[..g.ow].copy_from_slice(src);
                    }
                    for (t, dt) in d.iter_mut().enumerate() {
                        let off = tap_offset(&g, sub, ww, t / g.k, t % g.k);
                        *dt += dot(wide, &input[off..off + wide.len()]);
                    }
                }
            },
        );
        let dx = Tensor::from_vec(dx, x.shape(), x.device())?;
        let dw = Tensor::from_vec(dw, w.shape(), w.device())?;
        Ok((Some(dx), Some(dw)))
    }
}

/// The depthwise convolution's input gradient by scattering each output's gradient through
/// the kernel (any stride).
fn dx_scatter(g: &Geom, wv: &[f32], gv: &[f32], dx: &mut [f32]) {
    let (plane_in, plane_out, kk) = (g.h * g.w, g.oh * g.ow, g.k * g.k);
    par_planes(dx, plane_in, |p, d| {
        let c = p % g.c;
        let wk = &wv[c * kk..(c + 1) * kk];
        let go = &gv[p * plane_out..(p + 1) * plane_out];
        for ky in 0..g.k {
            let (oy0, oy1) = g.valid(ky, g.h, g.oh);
            for kx in 0..g.k {
                let wvk = wk[ky * g.k + kx];
                let (ox0, ox1) = g.valid(kx, g.w, g.ow);
                for oy in oy0..oy1 {
                    let iy = oy * g.stride + ky - g.pad;
                    for ox in ox0..ox1 {
                        d[iy * g.w + ox * g.stride + kx - g.pad] += wvk * go[oy * g.ow + ox];
                    }
                }
            }
        }
    });
}

/// `sum a[i] b[i]` in eight lanes (so that it vectorises), with fused multiply-adds where the
/// CPU has them.
#[allow(unsafe_code)] // the one call of a `target_feature` function, after the CPU check
fn dot(a: &[f32], b: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        #[target_feature(enable = "avx2,fma")]
        fn dot_avx2_fma(a: &[f32], b: &[f32]) -> f32 {
            dot_lanes::<true>(a, b)
        }
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        return unsafe { dot_avx2_fma(a, b) };
    }
    dot_lanes::<false>(a, b)
}

#[inline(always)]
fn dot_lanes<const FMA: bool>(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] = if FMA {
                x[l].mul_add(y[l], acc[l])
            } else {
                acc[l] + x[l] * y[l]
            };
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

/// What follows a batch norm in evaluation mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Post {
    None,
    Relu,
    HardSwish,
}

/// A batch norm in evaluation mode folded into `x * scale[c] + shift[c]`, and the activation
/// after it: inference applies both in the pass that writes a convolution's output (in place
/// after a matrix product, at the copy-out of a depthwise convolution's plane).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Affine {
    /// Per channel, what multiplies the convolution's output.
    pub(crate) scale: Vec<f32>,
    /// Per channel, what is added after the product.
    pub(crate) shift: Vec<f32>,
    /// The activation that follows.
    pub(crate) post: Post,
}

/// `o = post(o * k + b)`.
#[inline(always)]
fn affine_in_place(o: &mut [f32], k: f32, b: f32, post: Post) {
    match post {
        Post::None => o.iter_mut().for_each(|v| *v = *v * k + b),
        Post::Relu => o.iter_mut().for_each(|v| *v = (*v * k + b).max(0.0)),
        Post::HardSwish => o
            .iter_mut()
            .for_each(|v| *v = Hard::Swish.value(*v * k + b)),
    }
}

/// [`affine_in_place`], in AVX2 where the CPU has it.
#[allow(unsafe_code)] // the one call of a `target_feature` function, after the CPU check
fn affine_plane(o: &mut [f32], k: f32, b: f32, post: Post) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        return unsafe { affine_plane_avx2_fma(o, k, b, post) };
    }
    affine_in_place(o, k, b, post);
}

/// [`affine_plane`] for CPUs with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn affine_plane_avx2_fma(o: &mut [f32], k: f32, b: f32, post: Post) {
    affine_in_place(o, k, b, post);
}

/// Applies `affine` to `y` (`[N, C, H, W]`) in place, a plane a task in parallel: `true`
/// when done, `false` (and `y` untouched) unless `y` is a contiguous f32 tensor on the CPU
/// with `affine`'s channel count. Only for a tensor nothing else holds: a convolution's
/// fresh output in evaluation mode.
pub(crate) fn apply_affine(y: &Tensor, affine: &Affine) -> Result<bool> {
    if !(y.device().is_cpu()
        && y.dtype() == candle_core::DType::F32
        && y.is_contiguous()
        && y.rank() == 4
        && y.dim(1)? == affine.scale.len()
        && affine.shift.len() == affine.scale.len())
    {
        return Ok(false);
    }
    y.inplace_op1(&InPlaceAffine(affine))?;
    Ok(true)
}

struct InPlaceAffine<'a>(&'a Affine);

impl candle_core::InplaceOp1 for InPlaceAffine<'_> {
    fn name(&self) -> &'static str {
        "batch-norm-activation-in-place"
    }

    fn cpu_fwd(&self, s: &mut CpuStorage, l: &Layout) -> candle_core::Result<()> {
        let (_, c, h, w) = l.shape().dims4()?;
        let a = self.0;
        match (s, l.contiguous_offsets()) {
            (CpuStorage::F32(v), Some((lo, hi))) => {
                par_planes(&mut v[lo..hi], h * w, |p, o| {
                    affine_plane(o, a.scale[p % c], a.shift[p % c], a.post)
                });
                Ok(())
            }
            _ => candle_core::bail!("batch norm in place: needs a contiguous f32 tensor"),
        }
    }
}

/// The depthwise convolution followed by `affine` (evaluation mode, no backward), applied as
/// each output plane is written; `None` off the CPU or for other than f32.
pub(crate) fn depthwise_affine(
    x: &Tensor,
    w: &Tensor,
    stride: usize,
    pad: usize,
    affine: &Affine,
) -> Result<Option<Tensor>> {
    if !(x.device().is_cpu() && x.dtype() == candle_core::DType::F32)
        || affine.scale.len() != x.dim(1)?
        || affine.shift.len() != affine.scale.len()
    {
        return Ok(None);
    }
    let op = DepthwiseAffine {
        conv: Depthwise { stride, pad },
        affine,
    };
    Ok(Some(x.apply_op2_no_bwd(w, &op)?))
}

struct DepthwiseAffine<'a> {
    conv: Depthwise,
    affine: &'a Affine,
}

impl CustomOp2 for DepthwiseAffine<'_> {
    fn name(&self) -> &'static str {
        "depthwise-conv2d-batch-norm-activation"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        self.conv.run(s1, l1, s2, l2, Some(self.affine))
    }
}

/// Batch statistics of one training-mode batch norm: per channel, the mean and the biased
/// variance.
pub(crate) type BatchStats = Arc<Mutex<Option<(Vec<f32>, Vec<f32>)>>>;

/// Training-mode batch norm of `x` (`[N, C, H, W]`) with `gamma` and `beta` (`[C]`), in one
/// pass forward and one backward on the CPU; the batch statistics land in `stats` for the
/// running averages. On other devices: `None`, and the caller composes it from tensor ops.
pub(crate) fn batch_norm_train(
    x: &Tensor,
    gamma: &Tensor,
    beta: &Tensor,
    eps: f64,
    stats: &BatchStats,
) -> Result<Option<Tensor>> {
    if !(x.device().is_cpu() && x.dtype() == candle_core::DType::F32) {
        return Ok(None);
    }
    let op = BnTrain {
        eps: eps as f32,
        stats: stats.clone(),
    };
    Ok(Some(x.contiguous()?.apply_op3(gamma, beta, op)?))
}

struct BnTrain {
    eps: f32,
    stats: BatchStats,
}

/// Per-channel sums over the batch and the plane: `f(value index within plane, plane)`.
fn channel_sums(
    n: usize,
    c: usize,
    plane: usize,
    f: impl Fn(usize, usize) -> (f64, f64) + Sync,
) -> Vec<(f64, f64)> {
    (0..c)
        .into_par_iter()
        .map(|ch| {
            let (mut a, mut b) = (0f64, 0f64);
            for k in 0..n {
                let p = k * c + ch;
                for i in 0..plane {
                    let (x, y) = f(i, p);
                    a += x;
                    b += y;
                }
            }
            (a, b)
        })
        .collect()
}

impl CustomOp3 for BnTrain {
    fn name(&self) -> &'static str {
        "batch-norm-train"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (n, c, h, w) = l1.shape().dims4()?;
        let (x, g, b) = (
            contiguous(s1, l1)?,
            contiguous(s2, l2)?,
            contiguous(s3, l3)?,
        );
        let plane = h * w;
        let m = (n * plane) as f64;
        let sums = channel_sums(n, c, plane, |i, p| {
            let v = x[p * plane + i] as f64;
            (v, v * v)
        });
        let mean: Vec<f32> = sums.iter().map(|s| (s.0 / m) as f32).collect();
        let var: Vec<f32> = sums
            .iter()
            .map(|s| ((s.1 / m - (s.0 / m).powi(2)).max(0.0)) as f32)
            .collect();
        let k: Vec<f32> = (0..c)
            .map(|ch| g[ch] / (var[ch] + self.eps).sqrt())
            .collect();
        let shift: Vec<f32> = (0..c).map(|ch| b[ch] - mean[ch] * k[ch]).collect();
        let mut out = x.to_vec();
        par_planes(&mut out, plane, |p, o| {
            affine_plane(o, k[p % c], shift[p % c], Post::None)
        });
        if let Ok(mut s) = self.stats.lock() {
            *s = Some((mean, var));
        }
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        gamma: &Tensor,
        _beta: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (n, c, h, w) = x.dims4()?;
        let plane = h * w;
        let m = (n * plane) as f32;
        let (mean, var) = match self.stats.lock().ok().and_then(|s| s.clone()) {
            Some(s) => s,
            None => candle_core::bail!("batch-norm backward without its forward statistics"),
        };
        let xv = x.flatten_all()?.to_vec1::<f32>()?;
        let gv = grad.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let gam = gamma.to_vec1::<f32>()?;
        let inv: Vec<f32> = var.iter().map(|v| 1.0 / (v + self.eps).sqrt()).collect();
        // Per channel: sum(dy) and sum(dy * xhat).
        let sums = channel_sums(n, c, plane, |i, p| {
            let ch = p % c;
            let dy = gv[p * plane + i] as f64;
            let xhat = ((xv[p * plane + i] - mean[ch]) * inv[ch]) as f64;
            (dy, dy * xhat)
        });
        let mut dx = vec![0f32; xv.len()];
        par_planes(&mut dx, plane, |p, d| {
            let ch = p % c;
            let (sdy, sdyx) = (sums[ch].0 as f32, sums[ch].1 as f32);
            let k = gam[ch] * inv[ch] / m;
            for i in 0..plane {
                let xhat = (xv[p * plane + i] - mean[ch]) * inv[ch];
                d[i] = k * (m * gv[p * plane + i] - sdy - xhat * sdyx);
            }
        });
        let dgamma: Vec<f32> = sums.iter().map(|s| s.1 as f32).collect();
        let dbeta: Vec<f32> = sums.iter().map(|s| s.0 as f32).collect();
        let dev = x.device();
        Ok((
            Some(Tensor::from_vec(dx, x.shape(), dev)?),
            Some(Tensor::from_vec(dgamma, c, dev)?),
            Some(Tensor::from_vec(dbeta, c, dev)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn data(n: usize, seed: u32) -> Vec<f32> {
        (0..n)
            .map(|i| {
                (((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) >> 8) % 1000) as f32
                    / 500.0
                    - 1.0
            })
            .collect()
    }

    fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    }

    fn var(v: Vec<f32>, shape: (usize, usize, usize, usize)) -> Var {
        Var::from_tensor(&Tensor::from_vec(v, shape, &Device::Cpu).unwrap()).unwrap()
    }

    /// Forward against candle's grouped convolution for each kernel and stride, square and
    /// not; backward against candle's on square inputs (candle's grouped backward is wrong on
    /// non-square ones, so those are checked by finite differences).
    /// Checks `ours` against candle's `theirs` (forward to 1e-5; gradients of
    /// `sum(out * r)` for `vars` to 1e-4 when `square`: candle's own backward is wrong on
    /// non-square inputs); returns `r` and our gradients, for the callers' finite differences.
    fn against_candle(
        ours: &Tensor,
        theirs: &Tensor,
        vars: [&Var; 2],
        square: bool,
        seed: u32,
        tag: &str,
    ) -> (Tensor, candle_core::backprop::GradStore) {
        assert_eq!(ours.dims(), theirs.dims());
        assert!(max_diff(ours, theirs) < 1e-5, "forward {tag}");
        let r =
            Tensor::from_vec(data(ours.elem_count(), seed), ours.shape(), &Device::Cpu).unwrap();
        let g1 = (ours * &r).unwrap().sum_all().unwrap().backward().unwrap();
        if square {
            let g2 = (theirs * &r)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            for v in vars {
                let d = max_diff(
                    g1.get(v.as_tensor()).unwrap(),
                    g2.get(v.as_tensor()).unwrap(),
                );
                assert!(d < 1e-4, "backward {tag}: {d}");
            }
        }
        (r, g1)
    }

    #[test]
    fn dense_conv_matches_candle_forward_and_backward() {
        for (k, s, h, w) in [(3, 2, 9, 9), (3, 1, 6, 7), (3, 2, 8, 11), (5, 2, 7, 7)] {
            let (n, c, o) = (2, 3, 4);
            let x = var(data(n * c * h * w, 5), (n, c, h, w));
            let wt = var(data(o * c * k * k, 9), (o, c, k, k));
            let p = (k - 1) / 2;
            let ours = dense_conv2d(x.as_tensor(), wt.as_tensor(), s, p).unwrap();
            let theirs = x.as_tensor().conv2d(wt.as_tensor(), p, s, 1, 1).unwrap();
            let tag = format!("k{k} s{s} {h}x{w}");
            let (r, g1) = against_candle(&ours, &theirs, [&x, &wt], h == w, 13, &tag);
            // The input's gradient against central differences, at a few pixels.
            let base = x
                .as_tensor()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            let grad = g1.get(x.as_tensor()).unwrap();
            let grad = grad.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let loss = |d: &[f32]| {
                let xt = Tensor::from_vec(d.to_vec(), x.shape(), &Device::Cpu).unwrap();
                let y = dense_conv2d(&xt, wt.as_tensor(), s, p).unwrap();
                (y * &r)
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap() as f64
            };
            for idx in [0, base.len() / 2 + 1, base.len() - 1] {
                let eps = 1e-2f32;
                let (mut plus, mut minus) = (base.clone(), base.clone());
                plus[idx] += eps;
                minus[idx] -= eps;
                let num = (loss(&plus) - loss(&minus)) / (2.0 * eps as f64);
                assert!(
                    (num - grad[idx] as f64).abs() < 2e-2,
                    "k{k} s{s} {h}x{w} [{idx}]: {num} vs {}",
                    grad[idx]
                );
            }
        }
    }

    #[test]
    fn depthwise_matches_grouped_conv() {
        for (k, s, h, w) in [
            (3, 1, 9, 9),
            (3, 2, 9, 9),
            (5, 1, 8, 8),
            (5, 2, 11, 11),
            (3, 2, 2, 2),
            (3, 1, 9, 10),
            (5, 2, 7, 12),
        ] {
            let (n, c) = (2, 3);
            let x = var(data(n * c * h * w, 7), (n, c, h, w));
            let wt = var(data(c * k * k, 3), (c, 1, k, k));
            let p = (k - 1) / 2;
            let ours = x
                .as_tensor()
                .apply_op2(wt.as_tensor(), Depthwise { stride: s, pad: p })
                .unwrap();
            let theirs = x.as_tensor().conv2d(wt.as_tensor(), p, s, 1, c).unwrap();
            let tag = format!("k{k} s{s} {h}x{w}");
            let (r, g1) = against_candle(&ours, &theirs, [&x, &wt], h == w, 11, &tag);
            if h != w {
                // Central differences of L = sum(out * r) on a few elements of x and w.
                let loss = |xv: &Tensor, wv: &Tensor| {
                    let o = xv.apply_op2(wv, Depthwise { stride: s, pad: p }).unwrap();
                    (o * &r)
                        .unwrap()
                        .sum_all()
                        .unwrap()
                        .to_scalar::<f32>()
                        .unwrap() as f64
                };
                for (v, other_is_w) in [(&x, true), (&wt, false)] {
                    let base = v
                        .as_tensor()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap();
                    let grad = g1
                        .get(v.as_tensor())
                        .unwrap()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap();
                    for idx in [0, base.len() / 3, base.len() - 1] {
                        let eps = 1e-2f32;
                        let mut plus = base.clone();
                        plus[idx] += eps;
                        let mut minus = base.clone();
                        minus[idx] -= eps;
                        let t = |d: Vec<f32>| Tensor::from_vec(d, v.shape(), &Device::Cpu).unwrap();
                        let (lp, lm) = if other_is_w {
                            (
                                loss(&t(plus), wt.as_tensor()),
                                loss(&t(minus), wt.as_tensor()),
                            )
                        } else {
                            (
                                loss(x.as_tensor(), &t(plus)),
                                loss(x.as_tensor(), &t(minus)),
                            )
                        };
                        let num = (lp - lm) / (2.0 * eps as f64);
                        assert!(
                            (num - grad[idx] as f64).abs() < 2e-2,
                            "k{k} s{s} {h}x{w} [{idx}]: {num} vs {}",
                            grad[idx]
                        );
                    }
                }
            }
        }
    }
}
