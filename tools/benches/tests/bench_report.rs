//! bench-report writes the report's tables (Markdown and CSV of the same cells) from one run's
//! measurements: here a small fixture of criterion estimates and OUT files, written to a
//! temporary directory. A table whose measurements are missing is not written, and the tables of
//! an earlier run are removed.

use std::path::Path;
use std::process::Command;

use serde_json::json;

fn write(path: &Path, v: &serde_json::Value) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, v.to_string()).unwrap();
}

/// A criterion result as criterion 0.5 stores it (`<id>/new/{benchmark,estimates,sample}.json`).
fn bench(criterion: &Path, id: &str, iters: &[f64], times: &[f64], median: f64) {
    let dir = criterion.join(id).join("new");
    write(&dir.join("benchmark.json"), &json!({ "full_id": id }));
    let est = json!({ "median": { "point_estimate": median }, "mean": { "point_estimate": median,
        "confidence_interval": { "lower_bound": median, "upper_bound": median } } });
    write(&dir.join("estimates.json"), &est);
    write(
        &dir.join("sample.json"),
        &json!({ "iters": iters, "times": times }),
    );
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn tables_from_a_small_fixture() {
    let tmp = std::env::temp_dir().join(format!("bench-report-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (criterion, out, tables) = (tmp.join("criterion"), tmp.join("out"), tmp.join("tables"));
    // core_step: per-iteration times of the samples are times / iters; the best is their least
    for (i, taps) in [10, 100, 1000].into_iter().enumerate() {
        let base = 70.0 + 10.0 * i as f64;
        let times = [10.0 * (base + 5.0), 20.0 * base];
        bench(
            &criterion,
            &format!("core_step/steady/{taps}"),
            &[10.0, 20.0],
            &times,
            base + 1.0,
        );
        let moving = [10.0 * (base + 20.0)];
        bench(
            &criterion,
            &format!("core_step/moving/{taps}"),
            &[10.0],
            &moving,
            base + 21.0,
        );
    }
    bench(
        &criterion,
        "fma/sse2_mul_add_32768",
        &[1.0],
        &[3360.0],
        3400.0,
    );
    let item = json!({ "what": "F = |y| (a cell with a bar)", "fma": 4, "other": 2 });
    let flops = json!([{ "taps": 100, "regime": "steady", "fma": 114, "other": 40, "ops": 154,
        "items": [item], "channels": [{ "sliding_moments": true, "moments": 3 }] }]);
    write(&out.join("flops.json"), &flops);
    std::fs::write(out.join("tree.txt"), "abc1234 a commit\n").unwrap();
    // a stale table of an earlier run (no profile in this one) and a file that is not a table
    std::fs::create_dir_all(&tables).unwrap();
    std::fs::write(tables.join("profile.md"), "| stale |\n").unwrap();
    std::fs::write(tables.join("notes.txt"), "kept").unwrap();

    let res = Command::new(env!("CARGO_BIN_EXE_bench-report"))
        .arg(&tables)
        .env("MODELFREE_BENCH_CRITERION", &criterion)
        .env("MODELFREE_BENCH_OUT", &out)
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );

    assert_eq!(
        read(&tables.join("core_step.md")),
        "| taps | estimator (channel 1 / channel 2) | reference at rest | reference moving |\n\
         |---|---|---|---|\n\
         | 10 |  | 70 ns (71 ns) | 90 ns (91 ns) |\n\
         | 100 | sliding moments (k = 3) | 80 ns (81 ns) | 100 ns (101 ns) |\n\
         | 1000 |  | 90 ns (91 ns) | 110 ns (111 ns) |\n"
    );
    // the CSV holds the same cells
    let mut csv = csv::Reader::from_path(tables.join("core_step.csv")).unwrap();
    let head: Vec<String> = csv.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(head[2], "reference at rest");
    let rows: Vec<Vec<String>> = csv
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 3);
    assert_eq!(
        rows[1],
        [
            "100",
            "sliding moments (k = 3)",
            "80 ns (81 ns)",
            "100 ns (101 ns)"
        ]
    );

    // 32768 multiply-adds in 3360 ns: 9.75 per ns; the bound of 154 ops at that rate is 15.8 ns
    assert!(read(&tables.join("fma_rate.md"))
        .contains("| sse2_mul_add_32768 | 32768 | 3.36 µs | 9.75 |"));
    let flops_md = read(&tables.join("flops.md"));
    assert!(flops_md.contains("| lower bound at 9.8/ns |"), "{flops_md}");
    assert!(
        flops_md.contains("| 100 | at rest | 114 | 40 | 154 | 15.8 ns | 80 ns | 5 | 15.8 ns | 5 |"),
        "{flops_md}"
    );
    // a bar inside a cell is escaped in Markdown, kept as is in the CSV
    assert!(read(&tables.join("flops_items.md"))
        .contains("| F = \\|y\\| (a cell with a bar) | 4 | 2 |"));
    assert!(read(&tables.join("flops_items.csv")).contains("F = |y| (a cell with a bar),4,2"));
    assert!(
        read(&tables.join("machine.md")).contains("| code measured | commit `abc1234 a commit` |")
    );

    // no measurements, no table; the stale table is gone, the other file stays
    for name in [
        "c_api",
        "closed_loop",
        "numpy",
        "memory",
        "fmu_state",
        "parts",
        "profile",
        "targets",
    ] {
        assert!(
            !tables.join(format!("{name}.md")).exists(),
            "{name}.md written without its data"
        );
        assert!(
            !tables.join(format!("{name}.csv")).exists(),
            "{name}.csv written without its data"
        );
    }
    assert_eq!(read(&tables.join("notes.txt")), "kept");
    let _ = std::fs::remove_dir_all(&tmp);
}
