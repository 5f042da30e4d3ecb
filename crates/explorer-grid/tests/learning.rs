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
