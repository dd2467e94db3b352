//! daemon/include/revctl_msg.h matches src/msg.rs: a C program compiled
//! with `cc` prints sizeof/offsetof of every field, compared with Rust's
//! `size_of` / `offset_of!`. Also checks the header's FNV-1a against
//! `revctl::msg::layout_hash`.

use std::mem::{offset_of, size_of};
use std::path::PathBuf;
use std::process::Command;

use revctl::description::{Description, DescriptionRequest};
use revctl::msg::{Hypothesis, JointState, Status, StatusRequest};

/// `(c struct, field, rust offset, rust size)` for every field.
macro_rules! fields {
    ($rust:ty, $c:literal, [$($f:ident),* $(,)?]) => {{
        fn size_of_field<T, F>(_: impl Fn(&T) -> &F) -> usize { size_of::<F>() }
        vec![$(($c, stringify!($f), offset_of!($rust, $f), size_of_field(|s: &$rust| &s.$f))),*]
    }};
}

/// `(c struct, size)`.
type StructSize = (&'static str, usize);
/// `(c struct, field, offset, size)`.
type FieldLayout = (&'static str, &'static str, usize, usize);

fn layout() -> (Vec<StructSize>, Vec<FieldLayout>) {
    let structs = vec![
        ("revctl_JointState", size_of::<JointState>()),
        ("revctl_Hypothesis", size_of::<Hypothesis>()),
        ("revctl_StatusRequest", size_of::<StatusRequest>()),
        ("revctl_Status", size_of::<Status>()),
        ("revctl_DescriptionRequest", size_of::<DescriptionRequest>()),
        ("revctl_Description", size_of::<Description>()),
    ];
    let mut f = fields!(
        JointState,
        "revctl_JointState",
        [seq, stamp_ns, layout_hash, nq, flags, q, v]
    );
    f.extend(fields!(
        Hypothesis,
        "revctl_Hypothesis",
        [
            seq,
            stamp_ns,
            window_start_ns,
            window_end_ns,
            layout_hash,
            pool_hash,
            n_active,
            flags,
            active,
            residues,
            gains,
            norm_initial,
            norm_final,
            norms_after,
            samples,
            n_norms,
            accepted,
            rejected,
            dropped
        ]
    ));
    f.extend(fields!(
        StatusRequest,
        "revctl_StatusRequest",
        [kind, reserved]
    ));
    f.extend(fields!(
        Status,
        "revctl_Status",
        [
            up_since_ns,
            up_since_unix_ns,
            now_ns,
            pid,
            hop,
            layout_hash,
            pool_hash,
            accepted,
            rejected_nan,
            rejected_nq,
            rejected_layout,
            rejected_time,
            rejected_other,
            dropped,
            filled,
            sessions,
            hypotheses,
            last_sample_ns,
            window_s,
            rate_hz,
            latency_p50_us,
            latency_p99_us,
            latency_max_us,
            hop_p50_us,
            hop_p99_us,
            latency_count,
            n_active,
            active
        ]
    ));
    f.extend(fields!(
        DescriptionRequest,
        "revctl_DescriptionRequest",
        [kind, reserved]
    ));
    f.extend(fields!(
        Description,
        "revctl_Description",
        [
            layout_hash,
            pool_hash,
            nq,
            nv,
            n_tasks,
            flags,
            robot,
            pool,
            contact,
            coordinates,
            tasks,
            kinds,
            dims
        ]
    ));
    (structs, f)
}

#[test]
fn c_header_matches_rust_layout() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let include = root.join("daemon/include");
    let (structs, fields) = layout();
    let robot = revctl::robot::Robot::hrp2();
    let names = robot.model.coordinate_names.join("\n");

    let mut c = String::from(
        "#include <stdio.h>\n#include <string.h>\n#include \"revctl_msg.h\"\nint main(void) {\n",
    );
    for (s, _) in &structs {
        c.push_str(&format!("  printf(\"{s} %zu\\n\", sizeof({s}));\n"));
    }
    for (s, f, _, _) in &fields {
        c.push_str(&format!(
            "  printf(\"{s}.{f} %zu %zu\\n\", offsetof({s}, {f}), sizeof((({s} *)0)->{f}));\n"
        ));
    }
    c.push_str("  printf(\"capacities %d %d\\n\", REVCTL_MAX_NQ, REVCTL_MAX_ACTIVE);\n");
    let escaped = names
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n");
    c.push_str(&format!(
        "  const char *names = \"{escaped}\";\n  printf(\"hash %llu\\n\", (unsigned long long)revctl_fnv1a64(names, strlen(names)));\n  return 0;\n}}\n"
    ));

    let dir = std::env::temp_dir().join(format!("revctl-c-header-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = dir.join("layout.c");
    let exe = dir.join("layout");
    std::fs::write(&src, &c).unwrap();
    let out = Command::new("cc")
        .args(["-std=c11", "-Wall", "-Werror", "-o"])
        .arg(&exe)
        .arg(&src)
        .arg("-I")
        .arg(&include)
        .output()
        .expect("a C compiler `cc` on PATH");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new(&exe).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    for (s, size) in &structs {
        assert_eq!(lines.next().unwrap(), format!("{s} {size}"), "sizeof {s}");
    }
    for (s, f, off, size) in &fields {
        assert_eq!(
            lines.next().unwrap(),
            format!("{s}.{f} {off} {size}"),
            "offset and size of {s}.{f} (C vs Rust)"
        );
    }
    assert_eq!(
        lines.next().unwrap(),
        format!(
            "capacities {} {}",
            revctl::msg::MAX_NQ,
            revctl::msg::MAX_ACTIVE
        ),
        "REVCTL_MAX_NQ and REVCTL_MAX_ACTIVE vs MAX_NQ and MAX_ACTIVE"
    );
    assert_eq!(
        lines.next().unwrap(),
        format!("hash {}", revctl::msg::layout_hash(&robot.model)),
        "revctl_fnv1a64 of the coordinate names vs layout_hash"
    );
    std::fs::remove_dir_all(&dir).ok();
}
