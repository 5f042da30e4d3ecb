//! The thread count changes the speed of a run, never its numbers: DDPG and SAC updates of
//! Table-2-size networks (whose products and Adam steps are split over the pool's threads,
//! `host::PARALLEL_MACS`) give the same weights, moments and state bit for bit in a pool of
//! one thread and of two.

use explorer_learn::common::stream_rng;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::checkpoint::TensorMap;
use explorer_learn::training::trainer::with_threads;
use rand::Rng;

/// Every tensor and the learner state after `updates` updates on a fixed random memory.
fn after_updates(algo: Algo, threads: usize, updates: usize) -> (TensorMap, serde_json::Value) {
    let (obs_dim, act_dim) = (518, 2);
    let mut cfg = AlgoConfig::preset(algo, Preset::Paper);
    let c = cfg.off_policy_mut().unwrap();
    c.hidden = vec![1024];
    c.batch_size = 128;
    c.memory_capacity = 1024;
    let c = cfg.off_policy().unwrap().clone();
    with_threads(threads, || {
        let mut agent = cfg.build(obs_dim, act_dim, stream_rng(3, 0)).unwrap();
        let mut memory = c.memory(obs_dim, act_dim);
        let mut rng = stream_rng(4, 0);
        let mut row =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
        for _ in 0..512 {
            let (o, a, n) = (row(obs_dim), row(act_dim), row(obs_dim));
            memory.push(&o, &a, 0.25, &n, false);
        }
        for _ in 0..updates {
            agent.update(&mut memory);
        }
        let mut t = TensorMap::default();
        let state = agent.save(&mut t);
        (t, state)
    })
    .unwrap()
}

#[test]
fn table2_updates_are_the_same_on_one_and_two_threads() {
    for algo in [Algo::Sac, Algo::Ddpg] {
        let (t1, s1) = after_updates(algo, 1, 3);
        let (t2, s2) = after_updates(algo, 2, 3);
        assert_eq!(s1, s2, "{algo:?} state");
        assert_eq!(t1.tensors.len(), t2.tensors.len());
        for ((name, (_, a)), (_, b)) in t1.tensors.iter().zip(t2.tensors.values()) {
            assert!(
                a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{algo:?} {name} differs between one and two threads"
            );
        }
    }
}
