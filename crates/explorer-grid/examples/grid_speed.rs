//! Times grid-network training steps and inference steps for a few settings.
use explorer_grid::train::{TrainOptions, train};
use explorer_grid::{GridConfig, GridModel, InputMode};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let batch: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(16);
    let place: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(256);
    let steps: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mode: InputMode = args
        .get(4)
        .map(|s| s.parse().unwrap())
        .unwrap_or(InputMode::Paper);
    let config = GridConfig {
        batch,
        place_cells: place,
        inputs: mode,
        ..GridConfig::default()
    };
    let mut model = GridModel::new(config, 1).unwrap();
    let out = std::env::temp_dir().join("grid-speed.safetensors");
    let opts = TrainOptions {
        steps,
        eval_every: 0,
        checkpoint_every: 0,
        out,
        time_limit_s: None,
    };
    let t = Instant::now();
    let s = train(&mut model, &opts, |p| {
        eprintln!(
            "step {} loss {:.3} err {:.2} km {:.1}s",
            p.step, p.loss, p.train_error_km, p.session_s
        )
    })
    .unwrap();
    eprintln!(
        "batch {batch} N {place}: {:.3} s/step ({:.1}s)",
        1.0 / s.steps_per_s,
        t.elapsed().as_secs_f64()
    );
    let mut f = explorer_grid::GridFeatures::new(&model, 1);
    let kin = [0.5f32, 0.5, 0.5, 0.6, 0.8, 0.0];
    let mut g = vec![0.0; 512];
    f.reset(0, &kin, &mut g);
    let n = 20000;
    let t = Instant::now();
    for _ in 0..n {
        f.step(0, &kin, &mut g);
    }
    eprintln!(
        "inference: {:.2} us/step",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
}
