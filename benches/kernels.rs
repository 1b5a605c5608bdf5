//! Kernel throughput: curved elements per second of the time-step element kernel
//! (geometry + element matrices + both loads), GPU adapter vs the CPU twin with 1 thread
//! and with all threads, for k = 2, 3, f64 and f32, on perturbed spheres of 3 sizes.
//!
//! A GPU row times `GpuAssembler::assemble` end to end: upload of X, u, v, both
//! kernels, readback and conversion into the host arrays. A CPU row times the same
//! element loop `Stepper::assemble` runs (`step_element` per element, rayon).
//!
//! Besides criterion's output it writes `target/bench-report/kernels.json` (rows: backend,
//! adapter, precision, k, elements, elements_per_second, seconds_per_call, threads) and
//! prints a table. The default meshes are icosphere levels 2, 3, 4 (320, 1280, 5120
//! curved elements), which keeps the whole run near 1–2 minutes on 2 cores with lavapipe;
//! `FDS_BENCH_LEVELS=3,4,5` picks other levels (level 5 = 20480 elements adds minutes on
//! lavapipe), `FDS_GPU_ADAPTER` an adapter by name.

use criterion::{BenchmarkId, Criterion, SamplingMode, Throughput};
use fds_gpu::assembly::element_loop::{CpuElementLoop, ElementLoop};
use fds_gpu::assembly::step::KernelParams;
use fds_gpu::fe::geometry::{ReferenceElement, Vec3};
use fds_gpu::gpu::{GpuAssembler, GpuContext, Precision};
use fds_gpu::mesh::builtin::{icosphere, ExactSurface};
use fds_gpu::mesh::Surface;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

#[derive(Clone, Debug, serde::Serialize)]
struct Row {
    backend: String,
    adapter: String,
    precision: String,
    k: usize,
    elements: usize,
    elements_per_second: f64,
    seconds_per_call: f64,
    threads: Option<usize>,
}

/// Per-call times seen by the criterion routines, keyed by benchmark id.
type Samples = RefCell<BTreeMap<String, (Row, Vec<f64>)>>;

/// u = (x₁, −x₀, 0.3 x₂) and a v^n ≠ u^n.
fn fields(surface: &Surface) -> (Vec<Vec3>, Vec<Vec3>) {
    let u: Vec<Vec3> = surface
        .nodes
        .iter()
        .map(|x| [x[1], -x[0], 0.3 * x[2]])
        .collect();
    let v = u
        .iter()
        .zip(&surface.nodes)
        .map(|(u, x)| [u[0] - 0.1 * x[0], u[1], u[2] + 0.05])
        .collect();
    (u, v)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn record(samples: &Samples, id: &str, row: &Row, seconds: f64) {
    samples
        .borrow_mut()
        .entry(id.to_string())
        .or_insert_with(|| (row.clone(), Vec::new()))
        .1
        .push(seconds);
}

fn main() {
    let mut criterion = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_millis(400))
        .nresamples(2000)
        .without_plots()
        .configure_from_args();
    let levels: Vec<usize> = std::env::var("FDS_BENCH_LEVELS")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![2, 3, 4]);
    let ctx = match GpuContext::new(std::env::var("FDS_GPU_ADAPTER").ok().as_deref(), true) {
        Ok(c) => Some(c),
        Err(e) => {
            eprintln!("\n!!!!! WARNING: no GPU adapter ({e}); GPU rows skipped !!!!!\n");
            None
        }
    };
    let all_threads = rayon::current_num_threads();
    let pools: Vec<(usize, rayon::ThreadPool)> = [1, all_threads]
        .into_iter()
        .filter_map(|n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .ok()
                .map(|p| (n, p))
        })
        .collect();
    let params = KernelParams {
        bdf2: None,
        tau: 1e-3,
        re: 1.0,
        be: 2.0,
        convection: true,
        mesh_drag: 0.0,
    };
    let samples: Samples = RefCell::new(BTreeMap::new());
    let t_start = Instant::now();

    for k in [2, 3] {
        let re = ReferenceElement::new(k);
        let mut group = criterion.benchmark_group(format!("element_step_k{k}"));
        group.sampling_mode(SamplingMode::Flat);
        for &level in &levels {
            let s = Surface::new(
                "p",
                icosphere(level),
                k,
                Some(ExactSurface::PerturbedSphere),
            );
            let ne = s.n_cells();
            let (u, v) = fields(&s);
            group.throughput(Throughput::Elements(ne as u64));

            let mut cpu = CpuElementLoop::new(&re, &s.velocity.cells);
            for (threads, pool) in &pools {
                let id = format!("k{k}/cpu-{threads}t/{ne}");
                let row = Row {
                    backend: "cpu".into(),
                    adapter: format!("CPU twin, rayon {threads} thread(s)"),
                    precision: "f64".into(),
                    k,
                    elements: ne,
                    elements_per_second: 0.0,
                    seconds_per_call: 0.0,
                    threads: Some(*threads),
                };
                group.bench_function(BenchmarkId::new(format!("cpu-{threads}t"), ne), |b| {
                    b.iter_custom(|iters| {
                        let t0 = Instant::now();
                        for _ in 0..iters {
                            pool.install(|| cpu.evaluate(&s.nodes, &u, &v, params))
                                .expect("CPU twin");
                        }
                        let dt = t0.elapsed();
                        record(&samples, &id, &row, dt.as_secs_f64() / iters as f64);
                        dt
                    })
                });
            }

            if let Some(ctx) = &ctx {
                for precision in [Precision::F64, Precision::F32] {
                    if precision == Precision::F64 && !ctx.has_f64() {
                        continue;
                    }
                    let mut gpu = match GpuAssembler::for_surface(ctx, &s, precision) {
                        Ok(g) => g,
                        Err(e) => {
                            eprintln!("GPU {precision} k={k} {ne} elements skipped: {e}");
                            continue;
                        }
                    };
                    let id = format!("k{k}/gpu-{precision}/{ne}");
                    let row = Row {
                        backend: "gpu".into(),
                        adapter: ctx.adapter_name().to_string(),
                        precision: precision.name().into(),
                        k,
                        elements: ne,
                        elements_per_second: 0.0,
                        seconds_per_call: 0.0,
                        threads: None,
                    };
                    group.bench_function(BenchmarkId::new(format!("gpu-{precision}"), ne), |b| {
                        b.iter_custom(|iters| {
                            let t0 = Instant::now();
                            for _ in 0..iters {
                                gpu.assemble(&s.nodes, &u, &v, None, params)
                                    .expect("GPU assemble");
                            }
                            let dt = t0.elapsed();
                            record(&samples, &id, &row, dt.as_secs_f64() / iters as f64);
                            dt
                        })
                    });
                }
            }
        }
        group.finish();
    }
    criterion.final_summary();

    let mut rows: Vec<Row> = samples
        .into_inner()
        .into_values()
        .map(|(mut row, mut t)| {
            let sec = median(&mut t);
            row.seconds_per_call = sec;
            row.elements_per_second = row.elements as f64 / sec;
            row
        })
        .collect();
    rows.sort_by(|a, b| {
        (a.k, a.elements, &a.backend, &a.precision, a.threads).cmp(&(
            b.k,
            b.elements,
            &b.backend,
            &b.precision,
            b.threads,
        ))
    });

    let target = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| format!("{}/target", env!("CARGO_MANIFEST_DIR")));
    let dir = std::path::Path::new(&target).join("bench-report");
    let path = dir.join("kernels.json");
    let written = std::fs::create_dir_all(&dir)
        .map_err(|e| e.to_string())
        .and_then(|_| serde_json::to_string_pretty(&rows).map_err(|e| e.to_string()))
        .and_then(|json| std::fs::write(&path, json).map_err(|e| e.to_string()));

    println!("\nElement kernel throughput (median seconds per call over criterion's samples)");
    println!(
        "{:<7} {:<36} {:<4} {:>2} {:>8} {:>12} {:>10}",
        "backend", "adapter", "prec", "k", "elements", "elements/s", "ms/call"
    );
    for r in &rows {
        println!(
            "{:<7} {:<36} {:<4} {:>2} {:>8} {:>12.0} {:>10.2}",
            r.backend,
            r.adapter,
            r.precision,
            r.k,
            r.elements,
            r.elements_per_second,
            1e3 * r.seconds_per_call
        );
    }
    match written {
        Ok(()) => println!("wrote {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
    println!("bench total {:.1} s", t_start.elapsed().as_secs_f64());
}
