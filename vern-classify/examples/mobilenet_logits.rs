//! Runs MobileNetV3 from a torchvision checkpoint converted to safetensors and prints one
//! JSON object, `{"logits": [[...]], "features": [[...]]}` (a row a batch item; features are
//! the pooled backbone output before the classifier head), for checking a conversion
//! against PyTorch.
//!
//! ```text
//! cargo run --release --example mobilenet_logits -- --weights W.safetensors --arch small --width 1.0 --image cat.png --size 224
//! cargo run --release --example mobilenet_logits -- --weights W.safetensors --arch large --width 1.0 --tensor input.safetensors
//! ```
//!
//! `--tensor T` is a safetensors file holding a tensor named `input` (NCHW, float32, already
//! normalised); `--image P --size S` resizes an image to S x S and normalises it with
//! ImageNet's mean and deviation. The number of classes is read from the checkpoint's
//! `classifier.3.weight`; a checkpoint without a head prints `"logits": null`.
//!
//! Converting a torchvision checkpoint: `from safetensors.torch import save_file;
//! save_file(torchvision.models.mobilenet_v3_small(weights="DEFAULT").state_dict(), "W.safetensors")`.

use std::path::PathBuf;

use vern_classify::candle_core::{DType, Device, Tensor};
use vern_classify::{
    Arch, MobileNetConfig, MobileNetV3, ParamStore, preprocess_into, read_safetensors,
};
use vern_core::{PixelRect, RgbImageView};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut weights, mut image, mut tensor) = (None::<PathBuf>, None::<PathBuf>, None::<PathBuf>);
    let (mut arch, mut width, mut size) = (Arch::Small, 1.0f64, 224usize);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut v = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--weights" => weights = Some(v("--weights")?.into()),
            "--arch" => arch = Arch::parse(&v("--arch")?).ok_or("--arch is small or large")?,
            "--width" => width = v("--width")?.parse()?,
            "--image" => image = Some(v("--image")?.into()),
            "--size" => size = v("--size")?.parse()?,
            "--tensor" => tensor = Some(v("--tensor")?.into()),
            "-h" | "--help" => {
                println!(
                    "usage: mobilenet_logits --weights W --arch small|large --width M (--image P --size S | --tensor T)"
                );
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?}").into()),
        }
    }
    let weights = weights.ok_or("--weights W is required")?;
    let device = Device::Cpu;
    let tensors = read_safetensors(&weights, &device)?;
    let num_classes = tensors.get("classifier.3.weight").map(|t| t.dims()[0]);
    let mut ps = ParamStore::new(&device, 0);
    let net = MobileNetV3::new(
        MobileNetConfig {
            arch,
            width,
            num_classes,
            ..MobileNetConfig::default()
        },
        &mut ps,
        "",
    )?;
    ps.load_from(&tensors, "")?;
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
