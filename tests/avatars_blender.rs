//! BVH out as Blender sees it: Blender itself (PyPI `bpy`, Blender as a Python module)
//! imports every BVH that `convert` writes from the bundled recordings (the Kinect v2
//! wave and the eight Bandai Namco clips), with "Update Scene FPS" ticked, and reports
//! the scene's frame rate, the animated frame count, the importer's "zero length bone"
//! warnings and which way the character faces in its rest pose and at the first frame.
//! Expected: 30 fps exactly, as many frames as the input (the Bandai clips: their own
//! `Frames:`), no zero-length bone, the rest pose facing Blender's front view (−Y), and
//! the motion facing where the original faces (the Bandai BVH imported as is; the Kinect
//! performer, who faced the sensor, faces the front view).

mod osc_support;

use osc_support::{have_python_module, require};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Imports each BVH (path, left thigh, right thigh) into an empty scene and prints one
/// JSON line per file.
const BLENDER_IMPORT: &str = r#"
import bpy, sys, json, io, contextlib
from mathutils import Vector
args = sys.argv[sys.argv.index("--") + 1:]
def facing(l, r):
    return list(Vector((0, 0, 1)).cross(r - l).normalized())
def fcurves(action):
    try:
        return list(action.fcurves)
    except AttributeError:  # Blender 4.4+: layered actions
        return [fc for layer in action.layers for strip in layer.strips
                for bag in strip.channelbags for fc in bag.fcurves]
for i in range(0, len(args), 3):
    path, left, right = args[i:i + 3]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    log = io.StringIO()
    with contextlib.redirect_stdout(log):
        bpy.ops.import_anim.bvh(filepath=path, global_scale=0.01, update_scene_fps=True,
                                update_scene_duration=True)
    scene = bpy.context.scene
    arm = [o for o in scene.objects if o.type == 'ARMATURE'][0]
    frames = {round(k.co[0]) for fc in fcurves(arm.animation_data.action) for k in fc.keyframe_points}
    mw = arm.matrix_world
    rest = facing(mw @ arm.data.bones[left].head_local, mw @ arm.data.bones[right].head_local)
    scene.frame_set(scene.frame_start)
    pose = facing(mw @ arm.pose.bones[left].head, mw @ arm.pose.bones[right].head)
    print(json.dumps({
        "path": path,
        "fps": scene.render.fps / scene.render.fps_base,
        "frames": len(frames),
        "zero_length": [l.split(":")[-1].strip() for l in log.getvalue().splitlines() if "zero length bone" in l],
        "rest_facing": rest,
        "pose_facing": pose,
        "shortest_bone_m": min(b.length for b in arm.data.bones),
    }), flush=True)
"#;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The `Frames:` count of a BVH file.
fn frames_of(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .find_map(|l| l.trim().strip_prefix("Frames:"))
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

fn blender(files: &[(PathBuf, &str, &str)]) -> Vec<serde_json::Value> {
    let mut cmd = Command::new("python3");
    cmd.args(["-c", BLENDER_IMPORT, "--"]);
    for (p, l, r) in files {
        cmd.args([p.to_str().unwrap(), l, r]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "Blender failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = (0..3).map(|i| a[i] * b[i]).sum();
    dot.clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn blender_imports_converted_bvh_facing_front_at_30_fps_with_every_frame() {
    if require(
        "bpy (Blender as a Python module)",
        have_python_module("bpy"),
        "pip install bpy",
    )
    .is_none()
    {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut inputs: Vec<PathBuf> = vec![root().join("fixtures/kinect-v2/Ges01_wavehand.csv")];
    let mut bandai: Vec<PathBuf> = std::fs::read_dir(root().join("fixtures/bandai-namco"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    bandai.sort();
    assert_eq!(bandai.len(), 8);
    inputs.extend(bandai.iter().cloned());
    let mut files = Vec::new();
    for input in &inputs {
        let out = dir.path().join(format!(
            "{}.bvh",
            input.file_stem().unwrap().to_str().unwrap()
        ));
        let run = Command::new(env!("CARGO_BIN_EXE_moodcast"))
            .args(["convert", input.to_str().unwrap(), out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "convert {}: {}",
            input.display(),
            String::from_utf8_lossy(&run.stderr)
        );
        files.push((out, "LeftUpLeg", "RightUpLeg"));
    }
    // The Bandai originals, imported as they are, for the facing they should keep.
    for b in &bandai {
        files.push((b.clone(), "UpperLeg_L", "UpperLeg_R"));
    }
    let got = blender(&files);
    assert_eq!(got.len(), files.len(), "{got:?}");
    let front = [0.0, -1.0, 0.0];
    for (k, input) in inputs.iter().enumerate() {
        let g = &got[k];
        let name = input.file_name().unwrap().to_string_lossy();
        let fps = g["fps"].as_f64().unwrap();
        let frames = g["frames"].as_u64().unwrap() as usize;
        let written = frames_of(&files[k].0);
        let rest = angle_deg(vec3(&g["rest_facing"]), front);
        let pose = vec3(&g["pose_facing"]);
        eprintln!(
            "{name}: Blender {fps:.6} fps, {frames} frames (BVH {written}), zero-length {}, rest {rest:.1}° from the front view, first frame facing {pose:.2?}, shortest bone {:.4} m",
            g["zero_length"],
            g["shortest_bone_m"].as_f64().unwrap()
        );
        assert!((fps - 30.0).abs() < 1e-6, "{name}: {fps} fps");
        assert_eq!(frames, written, "{name}: Blender's frames vs the file's");
        assert!(
            g["zero_length"].as_array().unwrap().is_empty(),
            "{name}: {}",
            g["zero_length"]
        );
        assert!(g["shortest_bone_m"].as_f64().unwrap() > 0.005, "{name}");
        assert!(
            rest < 1.0,
            "{name}: the rest pose is {rest:.1}° off the front view"
        );
        if k == 0 {
            // The Kinect performer faced the sensor: the front view.
            let off = angle_deg(pose, front);
            assert!(off < 20.0, "{name}: {off:.1}° off the front view");
        } else {
            assert_eq!(frames, frames_of(input), "{name}: every input frame");
            let original = vec3(&got[inputs.len() + k - 1]["pose_facing"]);
            let off = angle_deg(pose, original);
            assert!(
                off < 3.0,
                "{name}: faces {pose:.2?}, the original {original:.2?} ({off:.1}°)"
            );
        }
    }
}
