//! How long one frame of the Experiments screen takes to draw: a 200-epoch experiment of three
//! seeds (chart with a min/max band, the diagnostics table, the ETA) on a 200x50 TestBackend.
//!
//! Two phases: the run growing from 1 to 200 epochs (a new row before every frame, as during
//! training), then 300 frames of the finished 200 epochs. Reports the mean and the maximum
//! frame time; the target is no frame over 16 ms (60 frames a second).
//!
//! Run with `cargo bench --bench tui_frame`.

use std::time::{Duration, Instant};

use ratatui::backend::TestBackend;
use ratatui::Terminal;

use spinup::lessons::Course;
use spinup::tui::jobs::GymStatus;
use spinup::tui::state::Progress;
use spinup::tui::theme::Theme;
use spinup::tui::{Action, App, ExpView};

#[path = "../tests/common/tui_fixture.rs"]
mod tui_fixture;

const EPOCHS: usize = 200;
const SEEDS: [u64; 3] = [0, 10, 20];
const TARGET: Duration = Duration::from_millis(16);

fn stats(name: &str, times: &[Duration]) -> Duration {
    let max = times.iter().copied().max().unwrap_or_default();
    let total: Duration = times.iter().sum();
    let mean = total / times.len().max(1) as u32;
    let mut sorted = times.to_vec();
    sorted.sort();
    let p99 = sorted
        .get(sorted.len().saturating_sub(1) * 99 / 100)
        .copied()
        .unwrap_or_default();
    println!(
        "{name:<34} frames {:>4}   mean {:>8.3} ms   p99 {:>8.3} ms   max {:>8.3} ms",
        times.len(),
        mean.as_secs_f64() * 1e3,
        p99.as_secs_f64() * 1e3,
        max.as_secs_f64() * 1e3
    );
    max
}

fn main() {
    let course = match Course::load_default() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cannot load the course: {e}");
            std::process::exit(1);
        }
    };
    let mut app = App::new(course, Progress::default(), None, Theme::colored());
    app.lab.set_gym(GymStatus::Unavailable("benchmark".into()));
    let mut exp = tui_fixture::experiment(&SEEDS, &[0, 0, 0], EPOCHS);
    for r in &mut exp.runs {
        r.rows.clear();
    }
    let index = app.lab.push_experiment(exp);
    app.apply(Action::OpenExperiments(ExpView::Show(index)));
    let mut terminal = match Terminal::new(TestBackend::new(200, 50)) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("cannot make a test terminal: {e}");
            std::process::exit(1);
        }
    };
    let mut draw = |app: &mut App| -> Duration {
        let t = Instant::now();
        if let Err(e) = terminal.draw(|f| app.draw(f)) {
            eprintln!("drawing failed: {e}");
            std::process::exit(1);
        }
        t.elapsed()
    };

    // Warm up (first-frame allocations).
    draw(&mut app);

    let mut growing = Vec::with_capacity(EPOCHS);
    for epoch in 0..EPOCHS {
        for (k, &seed) in SEEDS.iter().enumerate() {
            app.lab.experiments[index].runs[k]
                .rows
                .push(tui_fixture::ppo_row(epoch, seed, 4000));
        }
        growing.push(draw(&mut app));
    }
    let mut full = Vec::with_capacity(300);
    for _ in 0..300 {
        full.push(draw(&mut app));
    }

    // The chart alone, for comparison: most of a frame is drawing the braille lines.
    let curves = app.lab.experiments[index].curves();
    let area = ratatui::layout::Rect::new(0, 0, 200, 30);
    let mut chart_times = Vec::with_capacity(300);
    for _ in 0..300 {
        let mut buf = ratatui::buffer::Buffer::empty(area);
        let t = Instant::now();
        spinup::plot::render_chart(
            area,
            &mut buf,
            &curves,
            "TotalEnvInteracts",
            "Performance",
            "P",
        );
        chart_times.push(t.elapsed());
    }

    println!("Experiments screen, 200x50, {} seeds:", SEEDS.len());
    let m1 = stats("growing 1..200 epochs", &growing);
    let m2 = stats("200 epochs", &full);
    stats("the chart alone (200x30)", &chart_times);
    let worst = m1.max(m2);
    if worst > TARGET {
        println!(
            "SLOW: the worst frame took {:.3} ms (target {} ms)",
            worst.as_secs_f64() * 1e3,
            TARGET.as_millis()
        );
    } else {
        println!(
            "ok: every frame under {} ms (worst {:.3} ms)",
            TARGET.as_millis(),
            worst.as_secs_f64() * 1e3
        );
    }
}
