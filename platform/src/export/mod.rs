//! Output for people and other tools: charts of an evaluation ([`plot`]), OctoMap `.bt`
//! files ([`octomap_bt`]) and PLY point clouds ([`ply`]).

pub mod octomap_bt;
pub mod plot;
pub mod ply;

pub use plot::{line_chart_svg, plot_svg, write_svg, ChartLine, ChartPoint, ChartView, PlotView};
