use super::*;
use robowire_proto::geom::Pos;

fn free(g: &Grid, x: usize, y: usize) -> bool {
    g.is_free(Pos::new(x as i32, y as i32))
}

#[test]
fn every_corpus_floor_is_one_connected_part_of_its_size_class() {
    for spec in CORPUS {
        let s = generate(spec).stats();
        assert_eq!(s.components, 1, "{}: {s}", spec.name());
        match spec.size {
            "small" => assert!((300..2000).contains(&s.free), "{}: {s}", spec.name()),
            "large" => assert!(s.free >= 2500, "{}: {s}", spec.name()),
            other => panic!("size class {other}"),
        }
    }
}

#[test]
fn the_committed_corpus_files_are_what_the_generators_make() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/corpus");
    for spec in CORPUS {
        let path = dir.join(format!("{}.map", spec.name()));
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run `robowire map corpus`)", path.display()));
        assert_eq!(
            text,
            generate(spec).to_movingai(),
            "{} differs from its generator: run `robowire map corpus`",
            path.display()
        );
    }
}

#[test]
fn the_committed_scale_floors_are_what_the_generators_make_and_one_part() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/scale");
    for spec in SCALE {
        let grid = generate(spec);
        let s = grid.stats();
        assert_eq!((s.width, s.height, s.components), (256, 256, 1), "{s}");
        assert!(s.free >= 40_000, "{}: {s}", spec.name());
        let path = dir.join(format!("{}.map", spec.name()));
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run `robowire map scale`)", path.display()));
        assert!(text == grid.to_movingai(), "{} differs", path.display());
    }
}

#[test]
fn a_perfect_maze_opens_exactly_a_spanning_tree_of_walls() {
    // n × n maze cells of side k, joined by n² − 1 openings of k cells each: for n = 3, k = 2,
    // 9 · 4 + 8 · 2 = 52 free cells.
    let spec = Spec {
        family: Family::Maze {
            corridor: 2,
            cells: 3,
        },
        size: "small",
        width: 0,
        height: 0,
        seed: 7,
    };
    let g = generate(&spec);
    assert_eq!((g.width(), g.height()), (10, 10));
    assert_eq!(g.free_cells(), 52);
    for spec in CORPUS {
        if let Family::Maze { corridor, cells } = spec.family {
            let n = cells * cells;
            let want = n * corridor * corridor + (n - 1) * corridor;
            assert_eq!(generate(spec).free_cells(), want, "{}", spec.name());
        }
    }
}

#[test]
fn mirror_and_rotation_floors_are_symmetric() {
    for spec in CORPUS {
        let g = generate(spec);
        let (w, h) = (g.width(), g.height());
        for y in 0..h {
            for x in 0..w {
                match spec.family {
                    Family::Mirror => assert_eq!(
                        free(&g, x, y),
                        free(&g, w - 1 - x, y),
                        "{} at ({x}, {y})",
                        spec.name()
                    ),
                    Family::Rotation => assert_eq!(
                        free(&g, x, y),
                        free(&g, w - 1 - x, h - 1 - y),
                        "{} at ({x}, {y})",
                        spec.name()
                    ),
                    _ => {}
                }
            }
        }
    }
}

#[test]
fn a_twin_floor_repeats_its_left_wing_outside_the_door() {
    for spec in CORPUS.iter().filter(|s| s.family == Family::Twin) {
        let g = generate(spec);
        let (w, h) = (g.width(), g.height());
        let shift = (w + 3) / 2;
        let mut differ = 0;
        for y in 0..h {
            for x in 0..w - shift {
                differ += usize::from(free(&g, x, y) != free(&g, x + shift, y));
            }
        }
        // Only the door row's cell where the right wing's outer wall is opened.
        assert!(differ <= 1, "{}: {differ} cells differ", spec.name());
        assert!(g.free_cells() > 300);
    }
}

#[test]
fn a_file_stem_names_its_family() {
    assert_eq!(family_of("warehouse-10-20-10-2-2"), "warehouse");
    assert_eq!(family_of("maze-w2-small"), "maze-w2");
    assert_eq!(family_of("office-large"), "office");
    assert_eq!(family_of("maze-128-128-10"), "maze");
    assert_eq!(family_of("default"), "default");
    assert_eq!(family_of("lt_gallowstemplar_n"), "lt_gallowstemplar_n");
}
