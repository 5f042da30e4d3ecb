//! End-to-end tests of `explorer render` (issue #7).

use std::path::PathBuf;
use std::process::{Command, Output};

fn explorer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_explorer"))
        .args(args)
        .output()
        .expect("the explorer binary runs")
}

fn out_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("explorer-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn render_writes_a_gif_and_an_acmi_replay() {
    let dir = out_dir();
    let gif = dir.join("episode.gif");
    let acmi = dir.join("episode.acmi");
    let o = explorer(&[
        "render",
        "--policy",
        "expert",
        "--level",
        "0",
        "--seed",
        "1",
        "--every",
        "40",
        "--out",
        gif.to_str().unwrap(),
        "--acmi",
        acmi.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&gif).unwrap();
    assert!(bytes.starts_with(b"GIF89a"));
    let text = std::fs::read_to_string(&acmi).unwrap();
    assert!(text.starts_with("FileType=text/acmi/tacview\nFileVersion=2.2\n"));
    assert!(text.contains("Name=UCAV"));
}

#[test]
fn render_writes_one_png_frame() {
    let png = out_dir().join("frame.png");
    let o = explorer(&[
        "render",
        "--policy",
        "random",
        "--level",
        "1",
        "--seed",
        "3",
        "--step",
        "25",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG"));
}

#[test]
fn render_rejects_bad_input_with_exit_code_2() {
    let dir = out_dir();
    for args in [
        vec!["render", "--out", "frame.jpg"],
        vec!["render", "--policy", "no/such/run", "--out", "x.gif"],
        vec!["render", "--every", "0", "--out", "x.gif"],
        vec!["render", "--step", "3", "--out", "x.gif"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_explorer"))
            .args(&args)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
