use super::*;

#[test]
fn the_default_scenario_is_valid_and_round_trips_through_toml() {
    let sut = Scenario::default();
    sut.validate().unwrap();
    let back = Scenario::from_toml(&sut.to_toml(), "test").unwrap();
    assert_eq!(back, sut);
}

#[test]
fn a_partial_file_takes_defaults_for_the_rest() {
    let sut = Scenario::from_toml("agents = 3\npolicy = \"random\"\n", "t.toml").unwrap();
    assert_eq!(sut.agents, 3);
    assert_eq!(sut.policy, PolicyKind::Random);
    assert_eq!(sut.seed, Scenario::default().seed);
}

#[test]
fn unknown_keys_and_wrong_types_name_the_line() {
    let err = Scenario::from_toml("agents = 3\nagnets = 4\n", "t.toml").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("t.toml") && msg.contains("agnets") && msg.contains("line 2"),
        "{msg}"
    );
    let err = Scenario::from_toml("agents = -3\n", "t.toml").unwrap_err();
    assert!(err.to_string().contains("-3"), "{err}");
}

#[test]
fn out_of_range_values_name_field_and_value() {
    let sut = Scenario {
        pe: 1.5,
        ..Scenario::default()
    };
    let err = sut.validate().unwrap_err();
    assert_eq!(err.field, "pe");
    assert_eq!(err.value, "1.5");
    let sut = Scenario {
        agents: 0,
        ..Scenario::default()
    };
    assert_eq!(sut.validate().unwrap_err().field, "agents");
    let sut = Scenario {
        target_coverage: 0.0,
        ..Scenario::default()
    };
    assert_eq!(sut.validate().unwrap_err().field, "target_coverage");
    let sut = Scenario {
        starts: vec![[1, 1]],
        ..Scenario::default()
    };
    assert_eq!(sut.validate().unwrap_err().field, "starts");
    let sut = Scenario {
        cep_a: 10,
        cep_b: 5,
        ..Scenario::default()
    };
    assert_eq!(sut.validate().unwrap_err().field, "cep_b");
    let mut sut = Scenario::default();
    sut.learning.gamma = 1.0;
    assert_eq!(sut.validate().unwrap_err().field, "learning.gamma");
    let mut sut = Scenario::default();
    sut.medium.per = 1.2;
    assert_eq!(sut.validate().unwrap_err().field, "medium.per");
    let mut sut = Scenario::default();
    sut.medium.latency = 0;
    assert_eq!(sut.validate().unwrap_err().field, "medium.latency");
    let mut sut = Scenario::default();
    sut.medium.range = -1.0;
    assert_eq!(sut.validate().unwrap_err().field, "medium.range");
    for (f, want) in [
        (
            (|s: &mut Scenario| s.fl.round = 1) as fn(&mut Scenario),
            "fl.round",
        ),
        (|s| s.fl.deadline = 100, "fl.deadline"),
        (|s| s.fl.trim = 0.5, "fl.trim"),
        (|s| s.fl.quant = 4, "fl.quant"),
        (|s| s.fl.byzantine = 9, "fl.byzantine"),
        (|s| s.fl.lr = 0.0, "fl.lr"),
        (|s| s.fl.batch = 0, "fl.batch"),
        (|s| s.fl.l2 = f64::NAN, "fl.l2"),
        (|s| s.fl.norm_bound = 0.0, "fl.norm_bound"),
        (|s| s.fl.norm_bound = f64::INFINITY, "fl.norm_bound"),
        (|s| s.fl.epochs = 1_000_000_000, "fl.epochs"),
        (|s| s.fl.epochs = 0, "fl.epochs"),
        (|s| s.fl.batch = 1 << 20, "fl.batch"),
        (|s| s.fdp_depth = 1_000_000, "fdp_depth"),
        (
            |s| {
                s.fl.mode = FlMode::Fedavg;
                s.fl.model = ModelKind::Tree;
            },
            "fl.model",
        ),
        (
            |s| {
                s.fl.mode = FlMode::Vertical;
                s.fl.model = ModelKind::Tree;
            },
            "fl.model",
        ),
    ] {
        let mut sut = Scenario::default();
        f(&mut sut);
        assert_eq!(sut.validate().unwrap_err().field, want);
    }
}

#[test]
fn scaffold_goes_with_fedavg_only() {
    let mut sut = Scenario::default();
    (sut.fl.mode, sut.fl.correction) = (FlMode::Fedavg, Correction::Scaffold);
    assert!(sut.validate().is_ok());
    sut.fl.mode = FlMode::Local;
    let e = sut.validate().unwrap_err();
    assert_eq!(e.field, "fl.correction");
    assert!(e.to_string().contains("\"local\""), "{e}");
    (sut.fl.mode, sut.fl.quant) = (FlMode::Fedavg, 8);
    assert_eq!(sut.validate().unwrap_err().field, "fl.quant");
}

#[test]
fn vertical_needs_a_round_a_training_step_fits_in() {
    // A step takes 3 · 5 + 2 · 1 = 17 ticks at deadline 5 and latency 1.
    let mut sut = Scenario::default();
    sut.fl.mode = FlMode::Vertical;
    (sut.fl.round, sut.fl.deadline) = (16, 5);
    let e = sut.validate().unwrap_err();
    assert_eq!(e.field, "fl.round");
    assert!(e.to_string().contains("17 ticks"), "{e}");
    sut.fl.round = 17;
    assert!(sut.validate().is_ok());
}

#[test]
fn an_unknown_fl_key_in_a_scenario_file_is_named_with_its_line() {
    let err = Scenario::from_toml("seed = 2\n[fl]\nmode = \"fedavg\"\nrounds = 5\n", "s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("s.toml") && err.contains("rounds") && err.contains("line 4"),
        "{err}"
    );
    let err = Scenario::from_toml("[fl]\nmode = \"gossips\"\n", "s.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("gossips"), "{err}");
}

#[test]
fn policy_names_parse_and_unknown_ones_list_the_choices() {
    assert_eq!("frontier".parse::<PolicyKind>(), Ok(PolicyKind::Frontier));
    for p in PolicyKind::ALL {
        assert_eq!(p.name().parse::<PolicyKind>(), Ok(p));
    }
    let err = "greedy".parse::<PolicyKind>().unwrap_err();
    assert!(err.contains("greedy") && err.contains("random"));
}

#[test]
fn a_file_over_a_base_keeps_the_base_where_it_is_silent() {
    let mut base = Scenario {
        comm: CommMode::Share,
        ..Scenario::default()
    };
    base.fl.mode = FlMode::Fedavg;
    base.medium.kind = MediumKind::Multiwall;
    base.medium.multiwall.wall_db = 9.0;
    let text = "agents = 3\n[medium]\nkind = \"fixed\"\nper = 0.3\n[fl]\nround = 50\n";
    let sut = Scenario::from_toml_over(&base, text, "t.toml").unwrap();
    assert_eq!(sut.agents, 3);
    assert_eq!(
        sut.comm,
        CommMode::Share,
        "a key the file does not name keeps the base's"
    );
    assert_eq!((sut.medium.kind, sut.medium.per), (MediumKind::Fixed, 0.3));
    assert_eq!(sut.medium.multiwall.wall_db, 9.0, "tables merge key by key");
    assert_eq!((sut.fl.mode, sut.fl.round), (FlMode::Fedavg, 50));
    let err = Scenario::from_toml_over(&base, "agents = 3\nagnets = 4\n", "t.toml").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("t.toml") && msg.contains("agnets") && msg.contains("line 2"),
        "{msg}"
    );
}

#[test]
fn processes_may_differ_in_where_they_run_but_not_in_the_experiment() {
    let a = Scenario::default();
    let mut b = a.clone();
    b.net_latency_ms = Some(3);
    assert_eq!(
        differing_keys(&a.to_toml(), &b.to_toml()),
        vec!["net_latency_ms"]
    );
    assert!(experiment_keys(&a.to_toml(), &b.to_toml()).is_empty());
    b.seed = 7;
    assert_eq!(experiment_keys(&a.to_toml(), &b.to_toml()), vec!["seed"]);
    // The deadline is the agents' time plus the network's.
    assert_eq!((a.deadline_ms(), b.deadline_ms()), (2_000, 2_003));
    b.net_latency_ms = Some(600_001);
    let err = b.validate().unwrap_err().to_string();
    assert!(err.contains("net_latency_ms"), "{err}");
}

#[test]
fn two_scenarios_name_the_keys_where_they_differ() {
    let a = Scenario::default();
    let mut b = a.clone();
    assert!(differing_keys(&a.to_toml(), &b.to_toml()).is_empty());
    b.seed = 7;
    b.medium.per = 0.5;
    assert_eq!(
        differing_keys(&a.to_toml(), &b.to_toml()),
        vec!["medium.per".to_string(), "seed".to_string()]
    );
    assert_eq!(
        differing_keys("seed = 1", "seed = 1\nagents = 2"),
        vec!["agents"]
    );
    assert_eq!(differing_keys("seed = 1", ""), vec!["seed"]);
    assert_eq!(
        differing_keys("seed = 1", "seed = ["),
        vec!["(the whole scenario)"]
    );
}

#[test]
fn the_scenario_reference_lists_every_key_of_the_default() {
    let doc = include_str!("../../../docs/scenario.md");
    let t = toml::Table::try_from(Scenario::default()).unwrap();
    let mut keys = Vec::new();
    for (k, v) in &t {
        match v.as_table() {
            Some(inner) => {
                for (k2, v2) in inner {
                    match v2.as_table() {
                        Some(deeper) => keys.extend(deeper.keys().map(|k3| format!("{k2}.{k3}"))),
                        None => keys.push(k2.clone()),
                    }
                }
            }
            None => keys.push(k.clone()),
        }
    }
    for k in keys {
        assert!(
            doc.contains(&format!("| `{k}` |")),
            "docs/scenario.md lacks `{k}`"
        );
    }
}

#[test]
fn every_whole_number_key_is_checked_at_both_ends_of_its_range() {
    for (key, lo, hi) in INT_RANGES {
        for (v, ok) in [(*lo, true), (*hi, true), (hi + 1, false)]
            .into_iter()
            .chain((*lo > 0).then_some((lo - 1, false)))
        {
            // The keys whose bounds depend on these, at their widest.
            let base = Scenario {
                cep_b: 100_000,
                fl: FlConfig {
                    deadline: 1,
                    ..FlConfig::default()
                },
                ..Scenario::default()
            };
            let mut t = toml::Table::try_from(base).unwrap();
            let (table, leaf) = match key.split_once('.') {
                Some((t, l)) => (Some(t), l),
                None => (None, *key),
            };
            let at = match table {
                Some(name) => t.get_mut(name).unwrap().as_table_mut().unwrap(),
                None => &mut t,
            };
            at.insert(leaf.into(), toml::Value::Integer(v as i64));
            let text = toml::to_string(&t).unwrap();
            let s = Scenario::from_toml(&text, "t.toml");
            let checked = s.map(|s| s.validate().map_err(|e| e.field.to_string()));
            match (ok, checked) {
                (true, Ok(Ok(()))) => {}
                (false, Ok(Err(field))) => assert_eq!(field, *key),
                // Past the field's type (u32): refused when read, which names the key too.
                (false, Err(e)) => assert!(e.to_string().contains(leaf), "{e}"),
                (ok, other) => panic!("{key} = {v}: expected ok={ok}, got {other:?}"),
            }
        }
    }
}
