//! Output for people: charts of an evaluation ([`plot`]).

pub mod plot;

pub use plot::{plot_svg, write_svg, PlotView};
