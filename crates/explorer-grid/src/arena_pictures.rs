//! The pictures of the 2-D arena (issue 27 item 3), drawn with the 3-D network's picture
//! helpers ([`crate::pictures`]): the rate maps and spatial autocorrelograms of the units
//! with the highest 60° grid score (Banino et al. 2018, Fig. 2; Sorscher et al. 2019,
//! Fig. 2), and the histogram of every unit's score beside the two controls' shares.

use explorer_render::canvas::{Align, Canvas};
use explorer_render::text::Face;
use std::path::Path;

use crate::GridError;
use crate::arena_train::Scored;
use crate::pictures::{Area, DIM, INK, canvas, colour_bar, draw_square, save, score_histogram};
use crate::score::{BINS, RateMap, SAC_SIZE, autocorrelogram};

/// Units shown in the top-units picture.
pub const TOP_UNITS: usize = 12;

/// The rate map and autocorrelogram of each of the [`TOP_UNITS`] best units, side by side,
/// with its unit number and 60° score; `title` heads the picture.
pub fn top_units_picture(
    maps: &[RateMap],
    scores: &Scored,
    title: &str,
    path: &Path,
) -> Result<(), GridError> {
    let (px, spx) = (5.0f32, 5.0 * BINS as f32 / SAC_SIZE as f32);
    let cell = BINS as f32 * px;
    let (cols, pad, head) = (3usize, 18.0f32, 30.0f32);
    let rows = TOP_UNITS.div_ceil(cols);
    let pair = 2.0 * cell + 8.0;
    let w = (cols as f32 * (pair + pad) + pad) as u32;
    let h = (64.0 + rows as f32 * (cell + head) + 60.0) as u32;
    let mut c = canvas(w, h);
    heading(
        &mut c,
        w,
        title,
        "left: mean activity over 20 × 20 bins of the box; right: its autocorrelogram",
    );
    for (k, &unit) in scores.ranking().iter().take(TOP_UNITS).enumerate() {
        let (col, row) = (k % cols, k / cols);
        let x = pad + col as f32 * (pair + pad);
        let y = 64.0 + row as f32 * (cell + head);
        draw_square(&mut c, &maps[unit], BINS, (x, y + 16.0), px);
        let sac = autocorrelogram(&maps[unit]);
        draw_square(&mut c, &sac, SAC_SIZE, (x + cell + 8.0, y + 16.0), spx);
        let label = format!("unit {unit}: 60° score {:.2}", scores.s60[unit]);
        c.text(x, y + 10.0, &label, Face::Bold, 11.0, INK, Align::Left);
    }
    let bar_w = 240.0;
    colour_bar(
        &mut c,
        (w as f32 - bar_w) / 2.0,
        h as f32 - 44.0,
        bar_w,
        12.0,
        "min",
        "max",
        "each map scaled to its own range",
    );
    save(&c, path)
}

/// The histogram of the trained units' 60° scores, with the shares above 0.3 and 0.8 of
/// the trained network and of the two controls in the subtitle.
pub fn histogram_picture(
    trained: &Scored,
    controls: (&Scored, &Scored),
    title: &str,
    path: &Path,
) -> Result<(), GridError> {
    let (w, h) = (640u32, 420u32);
    let mut c = canvas(w, h);
    let plot = Area {
        x: 60.0,
        y: 80.0,
        w: 550.0,
        h: 270.0,
    };
    score_histogram(&mut c, plot, &trained.s60, "grid score (60°)");
    let (untrained, shuffled) = controls;
    let share = |s: &Scored, t| 100.0 * s.share_above(t);
    let sub = format!(
        "above 0.3 (dashed) / 0.8: trained {:.1} / {:.1} %, untrained {:.1} / {:.1} %, \
         shuffled maps {:.1} / {:.1} %",
        share(trained, 0.3),
        share(trained, 0.8),
        share(untrained, 0.3),
        share(untrained, 0.8),
        share(shuffled, 0.3),
        share(shuffled, 0.8),
    );
    heading(&mut c, w, title, &sub);
    save(&c, path)
}

/// The title and subtitle of a picture of width `w`.
fn heading(c: &mut Canvas, w: u32, title: &str, subtitle: &str) {
    let x = w as f32 / 2.0;
    c.text(x, 24.0, title, Face::Bold, 15.0, INK, Align::Center);
    c.text(x, 44.0, subtitle, Face::Sans, 12.0, DIM, Align::Center);
}
