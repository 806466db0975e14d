//! Runs MobileNetV3 from a torchvision checkpoint converted to safetensors and prints one
//! JSON object, `{"logits": [[...]], "features": [[...]]}` (a row a batch item; features are
//! the pooled backbone output before the classifier head), for checking a conversion
//! against PyTorch.
//!
//! ```text
//! cargo run --release -p vern-classify --example mobilenet_logits -- --weights W.safetensors --arch small --width 1.0 --image cat.png --size 224
//! cargo run --release -p vern-classify --example mobilenet_logits -- --weights W.safetensors --arch large --width 1.0 --tensor input.safetensors
//! ```
//!
//! `--tensor T` is a safetensors file holding a tensor named `input` (NCHW, float32, already
//! normalised); `--image P --size S` resizes an image to S x S and normalises it with
//! ImageNet's mean and deviation. The number of classes is read from the checkpoint's
//! `classifier.3.weight`; a checkpoint without a head prints `"logits": null`.
//!
//! Converting a torchvision checkpoint: `from safetensors.torch import save_file;
//! save_file(torchvision.models.mobilenet_v3_small(weights="DEFAULT").state_dict(), "W.safetensors")`.

mod common;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::candle_core::{DType, Device, Tensor};
use vern_classify::candle_nn::VarBuilder;
use vern_classify::{Arch, MobileNetConfig, MobileNetV3, preprocess_into, read_safetensors};
use vern_core::{PixelRect, RgbImageView};

/// Runs MobileNetV3 from a converted torchvision checkpoint and prints its logits and pooled
/// features as JSON, to check the conversion against PyTorch.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The checkpoint, torchvision's state_dict in safetensors.
    #[arg(long, value_name = "FILE")]
    weights: PathBuf,
    /// small or large.
    #[arg(long, value_name = "ARCH", default_value = "small", value_parser = parse_arch)]
    arch: Arch,
    /// The width multiplier the checkpoint was built with.
    #[arg(long, value_name = "W", default_value_t = 1.0)]
    width: f64,
    /// An image, resized to SIZE x SIZE and normalised with ImageNet's mean and deviation.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with = "tensor",
        required_unless_present = "tensor"
    )]
    image: Option<PathBuf>,
    /// The input size for --image, px.
    #[arg(long, value_name = "PX", default_value_t = 224)]
    size: usize,
    /// A safetensors file holding a tensor named input (NCHW, float32, already normalised).
    #[arg(long, value_name = "FILE")]
    tensor: Option<PathBuf>,
}

fn parse_arch(s: &str) -> Result<Arch, String> {
    Arch::parse(s).ok_or_else(|| format!("{s:?} is no architecture: small or large"))
}

fn main() -> ExitCode {
    common::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let (weights, arch, width, image, size, tensor) = (
        args.weights,
        args.arch,
        args.width,
        args.image,
        args.size,
        args.tensor,
    );
    let device = Device::Cpu;
    let tensors = read_safetensors(&weights, &device)?;
    let num_classes = tensors.get("classifier.3.weight").map(|t| t.dims()[0]);
    // The checkpoint's tensors through candle-nn's own builder, as a candle model loads them.
    let vb = VarBuilder::from_tensors(tensors, DType::F32, &device);
    let net = MobileNetV3::new(
        MobileNetConfig {
            arch,
            width,
            num_classes,
            ..MobileNetConfig::default()
        },
        vb,
    )?;
    let x = match (image, tensor) {
        (Some(p), None) => {
            let img = image::open(&p)?.to_rgb8();
            let (w, h) = img.dimensions();
            let view = RgbImageView::new(w, h, img.as_raw())?;
            let mut buf = vec![0f32; 3 * size * size];
            preprocess_into(
                view,
                PixelRect {
                    u0: 0,
                    v0: 0,
                    u1: w,
                    v1: h,
                },
                size,
                &mut buf,
            )?;
            Tensor::from_vec(buf, (1, 3, size, size), &device)?
        }
        (None, Some(p)) => read_safetensors(&p, &device)?
            .remove("input")
            .ok_or("the --tensor file holds no tensor named `input`")?
            .to_dtype(DType::F32)?,
        _ => return Err("give exactly one of --image P or --tensor T".into()),
    };
    let out = net.forward(&x, false)?;
    let rows = |t: &Tensor| -> Result<String, Box<dyn std::error::Error>> {
        let v = t.to_vec2::<f32>()?;
        Ok(format!(
            "[{}]",
            v.iter()
                .map(|r| format!(
                    "[{}]",
                    r.iter()
                        .map(|x| format!("{x}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ))
    };
    let logits = match &out.logits {
        Some(l) => rows(l)?,
        None => "null".into(),
    };
    println!(
        "{{\"logits\": {logits}, \"features\": {}}}",
        rows(&out.features)?
    );
    Ok(())
}
