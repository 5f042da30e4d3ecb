//! A short training run learns: the loss falls and the decoded position beats the
//! box-centre baseline by at least 3× (issue 5). Small network, short blocks, paper inputs.

use explorer_grid::eval::evaluate;
use explorer_grid::train::{TrainOptions, train};
use explorer_grid::{GridConfig, GridModel, InputMode};

#[test]
fn a_short_training_run_lowers_the_loss_and_decodes_position() {
    let config = GridConfig {
        inputs: InputMode::Paper,
        place_cells: 64,
        place_scale: 0.12,
        lstm_units: 32,
        bottleneck: 64,
        block_steps: 50,
        batch: 8,
        lr: 3e-3,
        ..GridConfig::default()
    };
    let mut model = GridModel::new(config, 7).unwrap();
    let out = std::env::temp_dir().join(format!(
        "explorer-grid-learn-{}.safetensors",
        std::process::id()
    ));
    let opts = TrainOptions {
        steps: 1500,
        eval_every: 0,
        checkpoint_every: 0,
        out: out.clone(),
        time_limit_s: None,
    };
    let summary = train(&mut model, &opts, |_| {}).unwrap();
    let (first, last) = summary.loss_first_last;
    eprintln!("loss {first:.3} -> {last:.3} in {:.1} s", summary.session_s);
    assert!(last < first - 0.5, "loss {first} -> {last}");
    let report = evaluate(&model, 100, &[1, 25, 50], 1);
    for s in &report.steps {
        eprintln!(
            "step {}: model {:.2} km, centre {:.2} km, dead reckoning {:.2} km",
            s.step, s.model.mean_km, s.box_centre.mean_km, s.dead_reckoning.mean_km
        );
        assert!(s.model.mean_km * 3.0 < s.box_centre.mean_km, "{s:?}");
    }
    let back = GridModel::load(&out).unwrap();
    assert_eq!(back.params, model.params);
    std::fs::remove_file(&out).unwrap();
}

/// Banino et al.'s optimiser (RMSProp with momentum 0.9, per-element clipping): four steps in
/// one session equal two, a save, a reload and two more, bit for bit (its state is in the
/// model file), and differ from Adam's.
#[test]
fn rmsprop_with_momentum_resumes_exactly() {
    let config = GridConfig {
        inputs: InputMode::Velocity,
        place_cells: 16,
        lstm_units: 8,
        bottleneck: 12,
        block_steps: 10,
        batch: 2,
        lr: 1e-3,
        optimizer: explorer_grid::GridOptimizer::BANINO,
        clip_element: Some(1e-2),
        ..GridConfig::default()
    };
    let dir = std::env::temp_dir().join(format!("explorer-grid-rms-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let opts = |steps: u64, name: &str| TrainOptions {
        steps,
        eval_every: 0,
        checkpoint_every: 0,
        out: dir.join(name),
        time_limit_s: None,
    };
    let mut whole = GridModel::new(config.clone(), 5).unwrap();
    train(&mut whole, &opts(4, "whole.safetensors"), |_| {}).unwrap();
    let mut first = GridModel::new(config.clone(), 5).unwrap();
    train(&mut first, &opts(2, "parts.safetensors"), |_| {}).unwrap();
    let mut resumed = GridModel::load(&dir.join("parts.safetensors")).unwrap();
    assert!(resumed.rmsprop.is_some() && resumed.adam.is_none());
    train(&mut resumed, &opts(4, "parts.safetensors"), |_| {}).unwrap();
    assert_eq!(resumed.params, whole.params);
    let adam = GridConfig {
        optimizer: explorer_grid::GridOptimizer::Adam,
        ..config
    };
    let mut other = GridModel::new(adam, 5).unwrap();
    train(&mut other, &opts(4, "adam.safetensors"), |_| {}).unwrap();
    assert_ne!(other.params, whole.params);
    std::fs::remove_dir_all(&dir).unwrap();
}
