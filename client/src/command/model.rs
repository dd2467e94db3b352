//! `revctl model`: the model's sizes and, at one configuration, placements and
//! Jacobians — the JSON other tools (and the Pinocchio cross-check) read.

use std::io::Write;

use anyhow::{Context, Result};
use nalgebra::{Matrix3xX, Matrix6xX};
use revctl::model::{forward_kinematics, neutral, Data, FrameKind};
use serde_json::{json, Map, Value};

use crate::cli::ModelArgs;
use revctl::load;

pub fn run(args: ModelArgs) -> Result<()> {
    let robot = load::robot(args.robot.as_deref(), args.fixed_base)?;
    let model = &robot.model;
    if args.layout {
        let mut w = std::io::stdout().lock();
        if args.json {
            let out = json!({
                "robot": model.name,
                "nq": model.nq,
                "layout_hash": format!("{:#018x}", revctl::msg::layout_hash(model)),
                "coordinates": model.coordinate_names,
            });
            writeln!(w, "{out}")?;
        } else {
            let text = revctl::description::layout_text(&model.name, &model.coordinate_names);
            w.write_all(text.as_bytes())?;
        }
        return Ok(());
    }
    let q = match (&args.q, &args.posture) {
        (Some(src), _) => vector(src)?,
        (None, Some(p)) => robot.posture(p)?.to_vec(),
        (None, None) => neutral(model),
    };
    let q_name = match &args.q {
        Some(s) if s == "-" => "stdin".to_owned(),
        Some(s) => format!("file {s}"),
        None => "configuration".to_owned(),
    };
    let frame_names: Vec<String> = match &args.frames {
        Some(f) => f
            .iter()
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty())
            .collect(),
        None => model
            .frames
            .iter()
            .filter(|f| f.kind == FrameKind::Body)
            .map(|f| f.name.clone())
            .collect(),
    };
    let ids = frame_names
        .iter()
        .map(|n| model.frame_id(n))
        .collect::<Result<Vec<_>, _>>()?;
    let mut data = Data::new(model);
    let kin = forward_kinematics(model, &mut data, &q).with_context(|| q_name.clone())?;
    let mut j6 = Matrix6xX::zeros(model.nv);
    let mut j3 = Matrix3xX::zeros(model.nv);
    let mut frames = Map::new();
    for (name, id) in frame_names.iter().zip(&ids) {
        let m = kin.frame_placement(*id);
        kin.frame_jacobian(*id, &mut j6);
        frames.insert(
            name.clone(),
            json!({
                "translation": m.translation.as_slice(),
                "rotation": rows(m.rotation.row_iter().map(|r| r.iter().copied().collect())),
                "jacobian": rows(j6.row_iter().map(|r| r.iter().copied().collect())),
            }),
        );
    }
    kin.com_jacobian(&mut j3);
    let com = kin.com();
    let out = json!({
        "robot": model.name,
        "nq": model.nq,
        "nv": model.nv,
        "coordinates": model.coordinate_names,
        "mass": model.total_mass,
        "frames": frames,
        "com": com.as_slice(),
        "com_jacobian": rows(j3.row_iter().map(|r| r.iter().copied().collect())),
    });
    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    if args.json {
        let text = serde_json::to_string(&out)?;
        writeln!(w, "{text}")?;
        return Ok(());
    }
    writeln!(
        w,
        "robot {}: nq {}, nv {}, mass {:.3} kg",
        model.name, model.nq, model.nv, model.total_mass
    )?;
    writeln!(w, "coordinates: {}", model.coordinate_names.join(" "))?;
    writeln!(w, "com: [{:.6}, {:.6}, {:.6}]", com.x, com.y, com.z)?;
    for (name, id) in frame_names.iter().zip(&ids) {
        let m = kin.frame_placement(*id);
        let t = m.translation;
        writeln!(
            w,
            "frame {name}: translation [{:.6}, {:.6}, {:.6}]",
            t.x, t.y, t.z
        )?;
        for r in m.rotation.row_iter() {
            writeln!(w, "    [{:9.6} {:9.6} {:9.6}]", r[0], r[1], r[2])?;
        }
    }
    writeln!(w, "(Jacobians: use --json)")?;
    Ok(())
}

fn rows(it: impl Iterator<Item = Vec<f64>>) -> Value {
    Value::Array(it.map(|r| json!(r)).collect())
}

/// A JSON array of numbers from a file or `-` (stdin).
pub fn vector(source: &str) -> Result<Vec<f64>> {
    let (name, text) = if source == "-" {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin(), &mut s)
            .context("stdin: cannot read")?;
        ("stdin".to_owned(), s)
    } else {
        (
            format!("file {source}"),
            load::read_text(std::path::Path::new(source))?,
        )
    };
    let values: Vec<serde_json::Value> =
        serde_json::from_str(&text).with_context(|| format!("{name}: not a JSON array"))?;
    values
        .iter()
        .enumerate()
        .map(|(i, v)| match v {
            serde_json::Value::Number(n) => n.as_f64().context("not representable"),
            serde_json::Value::String(s) if s.eq_ignore_ascii_case("nan") => Ok(f64::NAN),
            serde_json::Value::Null => Ok(f64::NAN),
            _ => anyhow::bail!("{name}: element {i} is not a number ({v})"),
        })
        .collect()
}
