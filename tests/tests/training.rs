//! Training end to end on synthetic scenes: the tiny preset overfits one pair, and a killed
//! run resumed from its checkpoint continues exactly as the uninterrupted run.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{DType, Device, Tensor};
use s3m_data::{self as data, Format};
use s3m_synth::{Layout, Rig, Variation, render_frame, write_frame};
use s3m_tests::parity::{compare, stereo_pair};
use s3m_trainer::config::Preset;
use s3m_trainer::export::Precision;
use s3m_trainer::import::{Checkpoint, resnet};
use s3m_trainer::loss::LossConfig;
use s3m_trainer::model::blocks::BatchStatistics;
use s3m_trainer::model::network::S3mNet;
use s3m_trainer::train::clip::clip_global_norm;
use s3m_trainer::train::evaluate::evaluate;
use s3m_trainer::train::loader::LoaderConfig;
use s3m_trainer::train::precision::TrainPrecision;
use s3m_trainer::train::run::{
    OptimConfig, RunOptions, Start, StepLog, TrainConfig, load_model, train,
};
use s3m_trainer::train::step::passes;
use std::path::Path;
use std::sync::Mutex;

/// Burn's CPU random generator is one per process: runs that initialise models at the same
/// time in parallel tests would draw each other's numbers. Each test here holds this lock.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn synth_set(dir: &Path, frames: u32, size: (u32, u32)) {
    let rig = Rig::default().resized(size.0, size.1);
    for i in 0..frames {
        let f = render_frame(&rig, 42, i, Variation::Clone);
        write_frame(Layout::Kitti2015, dir, 1, i, Variation::Clone, &rig, &f).unwrap();
    }
}

fn config(data: &Path, steps: usize, lr: f64) -> TrainConfig {
    TrainConfig {
        model: Preset::Tiny.config(19),
        loss: LossConfig::default(),
        augment: None,
        optim: OptimConfig {
            lr,
            ..OptimConfig::default()
        },
        batch_statistics: BatchStatistics::Matching,
        init: None,
        raft_stereo: None,
        ed_init: None,
        steps,
        batch: 1,
        accumulate: 1,
        precision: TrainPrecision::F32,
        seed: 7,
        data: data.to_path_buf(),
        format: Format::Kitti2015,
        val_fraction: 0.0,
        val_every: 0,
        val_frames: 1,
        checkpoint_every: 0,
    }
}

#[test]
fn tiny_overfits_one_synthetic_pair() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 1, (64, 32));
    let data = dir.path().join("training");
    // Measured (dev profile, 2 cores): 300 steps at lr 3e-3 reach EPE 0.056 px, Acc 97.6 %
    // (int8: 0.057 px, 95.0 %) in 48 s; 500 steps gave 0.057 px, 99.4 % in 90 s, which CI's
    // 30 minutes cannot spare for 1.8 pp of accuracy above the bound.
    let steps = 300;
    let cfg = config(&data, steps, 3e-3);
    let run = dir.path().join("run");
    let device = Device::flex();
    let t = std::time::Instant::now();
    let log = train(Start::New(&cfg), &run, &RunOptions::default(), &device).unwrap();
    for l in log.iter().step_by(50) {
        eprintln!(
            "step {} loss {:.4} seg {:.4} stereo {:.4} |g| {:.3}",
            l.step, l.loss, l.loss_segmentation, l.loss_stereo, l.grad_norm
        );
    }
    let (model, _) = load_model(&run, &device).unwrap();
    let set = data::open(Format::Kitti2015, &data).unwrap();
    let ev = evaluate(&model, set.as_ref(), &[0], &device).unwrap();
    let stereo = ev.stereo.unwrap();
    let (seg, _) = ev.segmentation.unwrap();
    eprintln!(
        "{steps} steps in {:.1} s: EPE {:.3}, Acc {:.2}",
        t.elapsed().as_secs_f64(),
        stereo.epe,
        seg.acc
    );
    assert!(stereo.epe < 0.5, "EPE {}", stereo.epe);
    assert!(seg.acc > 95.0, "pixel accuracy {}", seg.acc);

    // The trained weights on the core: the exported file computes what Burn does,
    // on the training pair and at a size that is not a multiple of 32.
    let classes = s3m_trainer::export::class_table(Format::Kitti2015, model.config()).unwrap();
    for precision in [Precision::F32, Precision::F16] {
        let net = match precision {
            Precision::F32 => model.clone(),
            Precision::F16 => s3m_trainer::export::round_to_f16(model.clone()),
        };
        let file = s3m_trainer::export::export(&net, classes, precision);
        let sample = set.sample(0).unwrap();
        let pairs = [(sample.left, sample.right), stereo_pair(37, 70, 4, 3)];
        for pair in &pairs {
            let d = compare(&net, &file, pair, &device);
            eprintln!("trained tiny {precision} {:?}: {d:?}", pair.0.dimensions());
            assert!(d.within_contract(), "trained tiny {precision}: {d:?}");
            assert!(
                d.disparity_range > 1.0,
                "a trained model predicts real disparities"
            );
        }
    }
    // The trained weights in int8: BN statistics that are not the identity folded,
    // core == reference bit for bit, and the integer network still fits the pair.
    let float = s3m_trainer::export::export(&model, classes, Precision::F32);
    let sample = set.sample(0).unwrap();
    let pair = (sample.left.clone(), sample.right.clone());
    let q = s3m_tests::int8::quantised(&float, std::slice::from_ref(&pair));
    s3m_tests::int8::assert_bit_exact("trained tiny int8", &q, &pair);
    let run = s3m_tests::int8::core_run(&q, &pair);
    let gt = sample.gt.disparity.as_ref().unwrap();
    let (w, h) = pair.0.dimensions();
    let (mut sum, mut n) = (0.0f64, 0usize);
    for y in 0..h {
        for x in 0..w {
            if let Some(d) = gt.get(x, y) {
                sum += f64::from((run.disparity[(y * w + x) as usize] - d).abs());
                n += 1;
            }
        }
    }
    let gt_labels = sample.gt.labels.as_ref().unwrap();
    let valid: Vec<_> = run
        .labels
        .iter()
        .zip(&gt_labels.ids)
        .filter(|(_, g)| **g != 255)
        .collect();
    let agree = valid.iter().filter(|(a, g)| a == g).count() as f64 / valid.len() as f64;
    eprintln!(
        "trained tiny int8: EPE {:.3} px, Acc {:.2} %",
        sum / n as f64,
        100.0 * agree
    );
    assert!(sum / (n as f64) < 1.0, "int8 EPE {}", sum / n as f64);
    assert!(agree > 0.9, "int8 pixel accuracy {agree}");
}

/// A run stopped after 3 of 6 steps (checkpoint every 2, so step 3 is lost and redone) and
/// resumed logs exactly the losses of the uninterrupted run, and ends with the same weights.
#[test]
fn resumed_run_continues_the_uninterrupted_loss_sequence() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 3, (64, 32));
    let data = dir.path().join("training");
    let mut cfg = config(&data, 6, 1e-3);
    cfg.checkpoint_every = 2;
    cfg.batch = 2;
    cfg.augment = Some(s3m_trainer::augment::AugmentConfig {
        crop: [32, 64],
        eraser_size: [4, 12],
        ..Default::default()
    });
    let device = Device::flex();
    let whole = train(
        Start::New(&cfg),
        &dir.path().join("a"),
        &RunOptions::default(),
        &device,
    )
    .unwrap();
    assert_eq!(whole.len(), 6);
    let b = dir.path().join("b");
    let first = train(
        Start::New(&cfg),
        &b,
        &RunOptions {
            stop_after: Some(3),
            ..Default::default()
        },
        &device,
    )
    .unwrap();
    assert_eq!(first.len(), 3);
    assert!(
        train(Start::New(&cfg), &b, &RunOptions::default(), &device).is_err(),
        "a second new run into the same folder is refused"
    );
    // Resumed with another number of loader threads: the samples are the same.
    let loader = LoaderConfig {
        workers: 3,
        ahead: 1,
    };
    let rest = train(
        Start::Resume,
        &b,
        &RunOptions {
            loader,
            ..Default::default()
        },
        &device,
    )
    .unwrap();
    assert_eq!(
        rest.first().map(|l| l.step),
        Some(3),
        "resumes after the step-2 checkpoint"
    );
    assert_eq!(
        &whole[2..],
        &rest[..],
        "continued losses equal the uninterrupted run's"
    );
    let log = |run: &str| std::fs::read_to_string(dir.path().join(run).join("log.jsonl")).unwrap();
    assert_eq!(log("a"), log("b"), "the log holds each step once");
    assert!(whole.windows(2).any(|w| w[0].loss != w[1].loss));
}

/// Two runs' steps have the same loss and gradient norm within `bound` relative, and the first
/// step changed the weights (so the second compares stepped weights).
fn same_steps(a: &[StepLog], b: &[StepLog], bound: f64) {
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(1e-12);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        eprintln!(
            "step {}: loss {} vs {}, |g| {} vs {}",
            x.step, x.loss, y.loss, x.grad_norm, y.grad_norm
        );
        assert!(rel(x.loss, y.loss) < bound, "loss {} vs {}", x.loss, y.loss);
        let (g, h) = (x.grad_norm, y.grad_norm);
        assert!(rel(g, h) < bound, "|g| {g} vs {h}");
    }
    assert!(a[0].loss != a[1].loss, "the first step changed the weights");
}

/// Two forward passes of one sample with their gradients summed (each loss halved) make the
/// step that one pass of a batch of both makes: the same loss, gradient norm and next loss.
/// One frame, so both samples are that frame and the batch's pixel means are the passes'
/// means; fixed statistics, so no batch norm sees the batch.
#[test]
fn accumulating_two_passes_of_one_equals_one_pass_of_two() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 1, (64, 32));
    let data = dir.path().join("training");
    let device = Device::flex();
    let mut two = config(&data, 2, 1e-3);
    two.batch_statistics = BatchStatistics::Fixed;
    two.batch = 2;
    let mut accumulated = two.clone();
    accumulated.batch = 1;
    accumulated.accumulate = 2;
    let a = train(
        Start::New(&two),
        &dir.path().join("a"),
        &RunOptions::default(),
        &device,
    )
    .unwrap();
    let b = train(
        Start::New(&accumulated),
        &dir.path().join("b"),
        &RunOptions::default(),
        &device,
    )
    .unwrap();
    same_steps(&a, &b, 1e-5);
    let mut zero = accumulated.clone();
    zero.accumulate = 0;
    let e = refusal(&zero, &dir.path().join("c"));
    assert!(e.contains("--accumulate"), "{e}");
}

/// Data parallel over two devices with a batch of two makes the step one device makes with that
/// batch: the same weights after it (the next step's loss) within 1e-5 relative. Two frames with
/// different numbers of valid pixels (three in the set, one held out), so the shards' loss
/// weights matter. Two burn-flex "devices" (the one CPU twice): each its own replica and
/// thread, as on two GPUs.
#[test]
fn two_devices_step_as_one_device_with_the_whole_batch() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 3, (64, 32));
    let data = dir.path().join("training");
    let device = Device::flex();
    let mut cfg = config(&data, 2, 1e-3);
    cfg.batch_statistics = BatchStatistics::Fixed;
    cfg.batch = 2;
    let one = train(
        Start::New(&cfg),
        &dir.path().join("a"),
        &RunOptions::default(),
        &device,
    )
    .unwrap();
    let parallel = RunOptions {
        replicas: vec![Device::flex()],
        ..Default::default()
    };
    let two = train(Start::New(&cfg), &dir.path().join("b"), &parallel, &device).unwrap();
    same_steps(&one, &two, 1e-5);
    cfg.batch = 1;
    let e = train(Start::New(&cfg), &dir.path().join("c"), &parallel, &device)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--batch 1 is smaller than the 2 devices"), "{e}");
}

/// Mixed precision follows f32 (bounds from measurements here, tiny on 64×32 scenes, lr 2e-4):
/// - one pass from the same weights on the same sample, relative to f32: bf16's loss and
///   gradient norm (8 significant bits; over 6 initialisations at most 1.9e-3 and 2.0e-2)
///   and f16's at a loss scale that does not overflow (11 bits; at most 9.4e-5 and 2.5e-3);
/// - 12 steps: bf16's losses stay within 2e-2 of f32's (measured 4.2e-3). f16 starts at
///   PyTorch's scale 65 536, whose first steps overflow here: they are skipped and halve it,
///   as logged, and the run then learns (its 20-step losses are not f32's: the skipped steps
///   took no update);
/// - the weights a mixed run saves are f32, and an f16 run killed and resumed logs what the
///   whole run did.
#[test]
fn mixed_precision_follows_f32() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 3, (64, 32));
    let data = dir.path().join("training");
    let device = Device::flex();
    let mut cfg = config(&data, 12, 2e-4);
    cfg.checkpoint_every = 6;
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs();

    device.seed(3);
    let train_device = device.clone().autodiff();
    let model = S3mNet::new(&cfg.model, &train_device).unwrap();
    let sample = data::open(Format::Kitti2015, &data)
        .unwrap()
        .sample(0)
        .unwrap();
    let pass = |precision, scale: f64| {
        let cfg = TrainConfig {
            precision,
            ..cfg.clone()
        };
        let batches = std::iter::once(Ok(vec![sample.clone()]));
        let p = passes(
            &model,
            std::slice::from_ref(&train_device),
            batches,
            &cfg,
            scale,
        )
        .unwrap();
        let norm = clip_global_norm(&model, &mut p.grads.unwrap(), f64::INFINITY, scale);
        (p.losses[0], norm)
    };
    let (loss, norm) = pass(TrainPrecision::F32, 1.0);
    for (precision, scale, loss_bound, norm_bound) in [
        (TrainPrecision::Bf16, 1.0, 5e-3, 5e-2),
        (TrainPrecision::F16, 1024.0, 5e-4, 1e-2),
    ] {
        let (l, n) = pass(precision, scale);
        eprintln!(
            "{precision}: one pass's loss {:.2e}, gradient norm {:.2e} relative",
            rel(loss, l),
            rel(norm, n)
        );
        assert!(rel(loss, l) < loss_bound, "{precision}: loss {l} vs {loss}");
        assert!(rel(norm, n) < norm_bound, "{precision}: |g| {n} vs {norm}");
    }

    let f32_run = train(
        Start::New(&cfg),
        &dir.path().join("f32"),
        &RunOptions::default(),
        &device,
    )
    .unwrap();
    for precision in [TrainPrecision::Bf16, TrainPrecision::F16] {
        cfg.precision = precision;
        let out = dir.path().join(precision.to_string());
        let log = train(Start::New(&cfg), &out, &RunOptions::default(), &device).unwrap();
        let worst = f32_run
            .iter()
            .zip(&log)
            .map(|(a, b)| rel(a.loss, b.loss))
            .fold(0.0, f64::max);
        eprintln!("{precision}: 12 steps' losses within {worst:.2e} of f32's");
        let (model, _) = load_model(&out, &device).unwrap();
        let mut dtypes = Vec::new();
        model.visit(&mut FloatTypes(&mut dtypes));
        assert!(
            dtypes.iter().all(|d| *d == DType::F32),
            "{precision}: {dtypes:?}"
        );
        if precision == TrainPrecision::Bf16 {
            assert!(worst < 2e-2, "bf16: {worst}");
            assert!(log.iter().all(|l| !l.skipped && l.loss_scale.is_none()));
            continue;
        }
        // Each skipped step halved the scale the next one used; the others kept it.
        let mut expected = 65536.0;
        for l in &log {
            assert_eq!(l.loss_scale, Some(expected), "f16 step {}", l.step);
            assert_eq!(l.skipped, !l.grad_norm.is_finite(), "f16 step {}", l.step);
            if l.skipped {
                expected /= 2.0;
            }
        }
        let skipped = log.iter().filter(|l| l.skipped).count();
        eprintln!("f16: {skipped} steps skipped, scale {expected} after them");
        assert!((1..5).contains(&skipped), "f16 skipped {skipped} steps");
        assert!(log[11].loss < 0.85 * log[0].loss, "f16 learns: {log:?}");
    }
    // f16, killed after step 6 and resumed (with its stored scale): the same log.
    let out = dir.path().join("f16-resumed");
    let stop = RunOptions {
        stop_after: Some(6),
        ..Default::default()
    };
    train(Start::New(&cfg), &out, &stop, &device).unwrap();
    let rest = train(Start::Resume, &out, &RunOptions::default(), &device).unwrap();
    assert_eq!(rest.len(), 6);
    let log = |run: &Path| std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    assert_eq!(
        log(&out),
        log(&dir.path().join("f16")),
        "the resumed f16 run logs what the uninterrupted one did"
    );
}

/// Collects the float types of a module's weights.
struct FloatTypes<'a>(&'a mut Vec<DType>);

impl ModuleVisitor for FloatTypes<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(param.val().dtype());
    }
}

/// The error a new run of `cfg` into `out` ends with.
fn refusal(cfg: &TrainConfig, out: &Path) -> String {
    train(
        Start::New(cfg),
        out,
        &RunOptions::default(),
        &Device::flex(),
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn bad_configurations_fail_before_training() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 1, (64, 32));
    let data = dir.path().join("training");
    let mut cfg = config(&data, 1, 1e-3);
    cfg.augment = Some(s3m_trainer::augment::AugmentConfig {
        crop: [320, 1000],
        ..Default::default()
    });
    let e = refusal(&cfg, &dir.path().join("r1"));
    assert!(e.contains("1000") && e.contains("320x1024"), "{e}");
    let mut cfg = config(&data, 1, 1e-3);
    cfg.model = Preset::Tiny.config(15);
    let e = refusal(&cfg, &dir.path().join("r2"));
    assert!(e.contains("15 classes") && e.contains("19"), "{e}");
    let cfg = config(&dir.path().join("nowhere"), 1, 1e-3);
    let e = refusal(&cfg, &dir.path().join("r3"));
    assert!(e.contains("nowhere"), "{e}");
    assert!(
        !dir.path().join("r1").join("log.jsonl").exists(),
        "nothing was trained"
    );
}

#[test]
fn a_run_can_start_from_another_runs_weights() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 2, (64, 32));
    let data = dir.path().join("training");
    let device = Device::flex();
    let mut pre = config(&data, 3, 1e-3);
    pre.checkpoint_every = 3;
    let a = dir.path().join("pre");
    train(Start::New(&pre), &a, &RunOptions::default(), &device).unwrap();
    // A step so small that it moves no weight visibly, with frozen statistics: what the
    // started run holds after it is what it started from.
    let mut next = config(&data, 1, 1e-12);
    next.checkpoint_every = 1;
    next.seed = 99;
    next.batch_statistics = BatchStatistics::Fixed;
    next.init = Some(a.clone());
    let b = dir.path().join("next");
    train(Start::New(&next), &b, &RunOptions::default(), &device).unwrap();
    let mut fresh = next.clone();
    fresh.init = None;
    let c = dir.path().join("fresh");
    train(Start::New(&fresh), &c, &RunOptions::default(), &device).unwrap();
    let image = || {
        burn::tensor::Tensor::<4>::random(
            [1, 3, 32, 64],
            burn::tensor::Distribution::Uniform(-1.0, 1.0),
            &device,
        )
    };
    let (left, right) = (image(), image());
    let disparity = |run: &Path| {
        let (model, _) = load_model(run, &device).unwrap();
        let out = model.forward(
            left.clone(),
            right.clone(),
            s3m_trainer::model::network::Mode::Test,
        );
        out.disparities[0]
            .clone()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    let max_diff = |x: &[f32], y: &[f32]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max)
    };
    let (pa, pb, pc) = (disparity(&a), disparity(&b), disparity(&c));
    assert!(
        max_diff(&pa, &pb) < 1e-3,
        "started from the weights: {}",
        max_diff(&pa, &pb)
    );
    assert!(
        max_diff(&pa, &pc) > 0.1,
        "a fresh run differs: {}",
        max_diff(&pa, &pc)
    );
    let stored: TrainConfig =
        serde_json::from_str(&std::fs::read_to_string(b.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        stored.init.as_deref(),
        Some(a.join("checkpoints").join("step_00000003").as_path()),
        "the run records the checkpoint it started from, not the moving `latest`"
    );
    // Another network is refused before anything is written.
    let mut other = next.clone();
    other.model.update.train_iters += 1;
    let d = dir.path().join("other");
    let e = refusal(&other, &d);
    assert!(
        e.contains("step_00000003") && e.contains("not this run's"),
        "{e}"
    );
    assert!(!d.join("config.json").exists());
}

/// A new run starts E^D from a torchvision ResNet-18 state dict (the trainer's fixture): its
/// checkpoint holds the file's weights (lr 0 leaves them as loaded), the RGB stem summed to
/// one channel. A network whose E^D is not the file's ResNet is refused, naming both.
#[test]
fn a_run_starts_e_d_from_a_torchvision_resnet() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 1, (64, 32));
    let data = dir.path().join("training");
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../trainer/tests/fixtures/torchvision/resnet18.pth");
    let ckpt = Checkpoint::open(&file).unwrap();
    let device = Device::flex();

    let mut cfg = config(&data, 1, 0.0);
    cfg.ed_init = Some(file.clone());
    let err = train(
        Start::New(&cfg),
        &dir.path().join("r0"),
        &RunOptions::default(),
        &device,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("resnet18.pth: holds ResNet-18, the network's E^D is a Basic ResNet"),
        "{err}"
    );

    cfg.model.ffa.disparity_encoder = resnet::geometry(&ckpt).unwrap();
    let run = dir.path().join("run");
    train(Start::New(&cfg), &run, &RunOptions::default(), &device).unwrap();
    let (model, stored) = load_model(&run, &device).unwrap();
    assert_eq!(stored.ed_init.as_deref(), Some(file.as_path()));
    let encoder = model.ffa.unwrap().disparity_encoder.unwrap();
    let values = |t: burn::tensor::Tensor<4>| t.into_data().try_to_vec_as::<f32>().unwrap();
    let conv = &encoder.stages[3][1].convs[1];
    assert_eq!(
        values(conv.weight.val()),
        ckpt.read_f32("layer4.1.conv2.weight").unwrap()
    );
    let rgb = ckpt.read_f32("conv1.weight").unwrap();
    let stem = values(encoder.stem.weight.val());
    assert_eq!(stem[0], rgb[0] + rgb[49] + rgb[98]);
    assert_eq!(
        stem[63 * 49 + 48],
        rgb[63 * 147 + 48] + rgb[63 * 147 + 97] + rgb[63 * 147 + 146]
    );
}

/// A new run starts its stereo branch from a RAFT-Stereo checkpoint written by the official
/// code (the trainer's fixture, hidden dims 32): its checkpoint holds the file's weights.
#[test]
fn a_run_starts_the_stereo_branch_from_raft_stereo() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    synth_set(dir.path(), 1, (64, 32));
    let data = dir.path().join("training");
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../trainer/tests/fixtures/raft-stereo/realtime.pth");
    let ckpt = Checkpoint::open(&file).unwrap();
    let device = Device::flex();
    let mut cfg = config(&data, 1, 0.0);
    cfg.model = Preset::RaftRealtime.config(19);
    cfg.model.update.hidden = 32;
    cfg.raft_stereo = Some(file);
    let run = dir.path().join("run");
    train(Start::New(&cfg), &run, &RunOptions::default(), &device).unwrap();
    let (model, _) = load_model(&run, &device).unwrap();
    let encoder = model.stereo.unwrap().encoder;
    let values = |t: burn::tensor::Tensor<4>| t.into_data().try_to_vec_as::<f32>().unwrap();
    assert_eq!(
        values(encoder.stem.conv.weight.val()),
        ckpt.read_f32("cnet.conv1.weight").unwrap()
    );
    let zqr = &encoder.context[1].zqr;
    assert_eq!(
        values(zqr.weight.val()),
        ckpt.read_f32("context_zqr_convs.1.weight").unwrap()
    );
}
