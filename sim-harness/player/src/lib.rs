//! A run player: one self-contained HTML page that replays swarm runs the way a robotics
//! user watches them. A canvas per run shows the region, the static sensors, the true light,
//! the light estimate and every robot with its trail, Voronoi cell and target; a time
//! slider, play/pause, speed and the arrow keys move one clock that drives every run side
//! by side (a sync against async comparison, say); the metrics are small line charts with
//! a cursor at the current time, and clicking one seeks. The page needs no network: its
//! script, style and data are inline, and it draws on canvases so that 1,000 robots stay
//! fluid.
//!
//! The caller fills [`PlayerRun`]s and calls [`render_html`].
//!
//! # Layout
//! - [`run`]: the input records ([`PlayerRun`], [`Frame`], [`RobotFrame`], [`Series`],
//!   [`Scale`]), serde structs in metres and seconds.
//! - `wire`: validation and the compact JSON the page reads (integer grid coordinates,
//!   column arrays); [`PageRenderError`].
//! - `render`: [`render_html`], the template filled in one pass, the data escaped for a
//!   `<script>` element.
//! - `assets/player.html`, `assets/player.css`, `assets/player.js`: the page (plain
//!   JavaScript, no framework), including its `#selftest` mode.
//!
//! The browser tests (`tests/browser.rs`) open rendered pages in headless Chromium and
//! check what the page's self-test wrote into its DOM. Set `RUN_PLAYER_ARTIFACTS` to a
//! folder to keep their pages and screenshot there.

mod render;
pub mod run;
mod wire;

pub use render::{Notes, render_html, render_page};
pub use run::{Frame, PlayerRun, RobotFrame, Scale, Series};
pub use wire::{PageRenderError, QUANTUM_OF_SIDE};
