//! The sweep's grid: `--set` parsing and expansion, unknown keys, invalid points, shards.

use std::path::PathBuf;

use celltwin::sweep::{Axis, Plan, ScenarioSource, Shard, SweepError};

fn default_scenario() -> ScenarioSource {
    ScenarioSource::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml")).unwrap()
}

fn axes(args: &[&str]) -> Vec<Axis> {
    args.iter().map(|a| a.parse().unwrap()).collect()
}

#[test]
fn the_grid_is_the_cartesian_product_of_set_values_with_consecutive_trial_ids() {
    let plan = Plan::new(vec![default_scenario(), default_scenario()], axes(&["placement.angle_deg=2,5,10", "conveyor.speed_mm_s=10,40", "trials=3"]), 2).unwrap();
    assert_eq!(plan.points.len(), 2 * 3 * 2);
    let labels: Vec<_> = plan.points[..3].iter().map(|p| p.set.iter().map(|(_, v)| v.as_str()).collect::<Vec<_>>()).collect();
    assert_eq!(labels, [["2", "10", "3"], ["2", "40", "3"], ["5", "10", "3"]]);
    for (i, p) in plan.points.iter().enumerate() {
        assert_eq!((p.id as usize, p.scenario as usize, p.first_trial_id), (i, i / 6, 6 * i as u64), "each point holds 2 seeds × 3 trials");
    }
    assert_eq!(plan.trial_count(), 72);
    let scenarios = plan.scenarios().unwrap();
    assert_eq!(scenarios[5].spec.placement.angle_deg, 10.0);
    assert_eq!(scenarios[5].spec.conveyor.speed_mm_s, 40.0);
    // trial 6·5 + 4 is point 5's seed replica 1 (seed 1 + 1), trial index 1
    let (p, seed, trial) = plan.locate(34).unwrap();
    assert_eq!((p.id, seed, trial), (5, 2, 1));
    assert!(plan.locate(72).is_none());
}

#[test]
fn set_values_split_only_at_top_level_commas_and_a_scalar_fills_an_array() {
    let a: Axis = "gantry.photo_position_mm=[600, -60],[600,-50]".parse().unwrap();
    assert_eq!(a.values, ["[600, -60]", "[600,-50]"]);
    let plan = Plan::new(vec![default_scenario()], vec![a, "frames=frame-b".parse().unwrap(), "cameras.online.position_mm[1]=55".parse().unwrap()], 1).unwrap();
    let s = plan.scenarios().unwrap();
    assert_eq!(s[1].spec.gantry.photo_position_mm, [600.0, -50.0]);
    assert_eq!(s[1].spec.frames, ["frame-b"]);
    assert_eq!(s[1].spec.cameras.online.position_mm, [0.0, 55.0, 0.0]);
    assert!(matches!("placement.angle_deg".parse::<Axis>(), Err(SweepError::BadSet { .. })));
    assert!(matches!("placement.angle_deg=2,,5".parse::<Axis>(), Err(SweepError::BadSet { .. })));
}

#[test]
fn an_unknown_set_key_is_an_error_listing_close_matches() {
    for (key, expected) in [("placement.angle_dg", "placement.angle_deg"), ("angle_deg", "placement.angle_deg"), ("camera.online.noise_sigma", "cameras.online.noise_sigma")] {
        let e = Plan::new(vec![default_scenario()], axes(&[&format!("{key}=1")]), 1).unwrap_err();
        let SweepError::UnknownKey { suggestions, .. } = &e else { panic!("{e}") };
        assert_eq!(suggestions.first().map(String::as_str), Some(expected), "{e}");
        assert!(e.to_string().contains(&format!("did you mean `{expected}`")), "{e}");
    }
    let e = Plan::new(vec![default_scenario()], axes(&["wobble=1"]), 1).unwrap_err();
    assert!(matches!(&e, SweepError::UnknownKey { suggestions, .. } if suggestions.is_empty()), "{e}");
}

#[test]
fn a_set_value_that_does_not_validate_names_the_point_and_the_field() {
    let e = Plan::new(vec![default_scenario()], axes(&["placement.angle_deg=5,200"]), 1).unwrap_err().to_string();
    assert!(e.contains("placement.angle_deg=200") && e.contains("field `placement.angle_deg`") && e.contains("out of range"), "{e}");
    let e = Plan::new(vec![default_scenario()], axes(&["trials=many"]), 1).unwrap_err().to_string();
    assert!(e.contains("trials=many"), "{e}");
}

#[test]
fn shards_k_of_n_partition_the_trials_exactly() {
    for n in 1..=5u32 {
        let shards: Vec<Shard> = (1..=n).map(|k| format!("{k}/{n}").parse().unwrap()).collect();
        for id in 0..100u64 {
            assert_eq!(shards.iter().filter(|s| s.contains(id)).count(), 1, "trial {id} of {n} shards");
        }
        for total in [0, 1, 7, 100] {
            assert_eq!(shards.iter().map(|s| s.len_of(total)).sum::<u64>(), total);
            for s in &shards {
                let ids: Vec<u64> = (0..).map(|k| s.nth_id(k)).take_while(|&id| id < total).collect();
                assert_eq!(ids, (0..total).filter(|&id| s.contains(id)).collect::<Vec<_>>());
            }
        }
    }
    for bad in ["0/4", "5/4", "1/0", "2", "a/b"] {
        assert!(matches!(bad.parse::<Shard>(), Err(SweepError::BadShard { .. })), "{bad}");
    }
}

#[test]
fn the_shard_comes_from_a_kubernetes_or_slurm_array_environment() {
    let env = |vars: &'static [(&'static str, &'static str)]| move |k: &str| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string());
    assert_eq!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "2"), ("CELLTWIN_SHARD_COUNT", "4")])).unwrap(), Shard::new(3, 4).unwrap());
    assert_eq!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "4")])).unwrap(), Shard::new(1, 4).unwrap());
    assert_eq!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_COUNT", "4")])).unwrap(), Shard::new(4, 4).unwrap());
    for bad in [&[("JOB_COMPLETION_INDEX", "2")][..], &[("JOB_COMPLETION_INDEX", "4"), ("CELLTWIN_SHARD_COUNT", "4")], &[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "4")], &[]] {
        assert!(Shard::from_env(env(bad)).is_err(), "{bad:?}");
    }
}

#[test]
fn the_sweep_command_rejects_bad_input_with_exit_2_and_a_clear_message() {
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    for (args, expected) in [
        (&["--set", "placement.angle_dg=2,5"][..], "did you mean `placement.angle_deg`"),
        (&["--set", "placement.angle_deg=2,500"], "field `placement.angle_deg`: 500 is out of range"),
        (&["--set", "placement.angle_deg"], "there is no `=`"),
        (&["--shard", "5/4"], "K must be between 1 and N"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("sweep").arg(&scenario).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
}
