//! The `grid` observation block (issue 5): 518 values (pos, vel, 512 features), the first
//! six equal to the game's own `pos,vel`, deterministic, and the batched engine equals
//! single environments.

use explorer_game::{GameConfig, ObsSpec};
use explorer_grid::features::KINEMATICS_DIM;
use explorer_grid::{GridConfig, GridEnv, GridFeatures, GridModel, InputMode};
use explorer_learn::adapters::env::Environment;
use explorer_learn::adapters::game::GameEnv;

fn model(inputs: InputMode) -> GridModel {
    GridModel::new(
        GridConfig {
            inputs,
            ..GridConfig::default()
        },
        5,
    )
    .unwrap()
}

fn play(env: &mut impl Environment, seed: u64, steps: usize) -> Vec<Vec<f32>> {
    env.reset(seed).unwrap();
    let mut out = vec![env.observation().to_vec()];
    for k in 0..steps {
        let a = [((k as f32) * 0.37).sin(), 0.2];
        env.step(&a).unwrap();
        out.push(env.observation().to_vec());
    }
    out
}

#[test]
fn the_grid_observation_has_518_values_and_is_deterministic() {
    for inputs in [InputMode::Paper, InputMode::Velocity] {
        let m = model(inputs);
        let mut env = GridEnv::game(&GameConfig::default(), &m).unwrap();
        assert_eq!(env.obs_dim(), 518);
        let a = play(&mut env, 9, 30);
        let mut other = GridEnv::game(&GameConfig::default(), &m).unwrap();
        assert_eq!(a, play(&mut other, 9, 30));
        // A reset restarts the LSTM: the same episode again gives the same features.
        assert_eq!(a, play(&mut env, 9, 30));
        // The first six values are the game's pos,vel.
        let mut game = GameEnv::new(&GameConfig {
            observation: ObsSpec::kinematics(),
            ..GameConfig::default()
        })
        .unwrap();
        let g = play(&mut game, 9, 30);
        for (x, y) in a.iter().zip(&g) {
            assert_eq!(&x[..KINEMATICS_DIM], &y[..]);
            assert!(x.iter().all(|v| v.is_finite()));
        }
        // The features change along the path.
        assert_ne!(a[1][6..], a[30][6..]);
    }
}

#[test]
fn batched_features_equal_single_environments() {
    let m = model(InputMode::Velocity);
    let n = 3;
    let mut batch = GridFeatures::new(&m, n);
    let mut singles: Vec<GridFeatures> = (0..n).map(|_| GridFeatures::new(&m, 1)).collect();
    let mut out = vec![0.0; n * 512];
    let mut one = vec![0.0; 512];
    for t in 0..20 {
        let rows: Vec<f32> = (0..n * 6)
            .map(|i| 0.5 + 0.4 * ((i as f32) * 0.7 + t as f32 * 0.1).sin())
            .collect();
        let reset: Vec<bool> = (0..n).map(|i| t == 0 || (t == 10 && i == 1)).collect();
        batch.step_batch(&rows, 6, &reset, &mut out);
        for i in 0..n {
            if reset[i] {
                singles[i].reset(0, &rows[i * 6..i * 6 + 6], &mut one);
            } else {
                singles[i].step(0, &rows[i * 6..i * 6 + 6], &mut one);
            }
            assert_eq!(&out[i * 512..(i + 1) * 512], &one[..]);
        }
    }
}
