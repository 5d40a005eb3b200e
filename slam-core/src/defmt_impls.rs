//! `defmt::Format` for the public types that cannot derive it: types that hold nalgebra values
//! (which do not implement `Format`), types that borrow whole images (printed as their size,
//! not their pixels) and the large state types (printed as a summary).
//!
//! Every other public type derives `Format` next to its definition with
//! `#[cfg_attr(feature = "defmt", derive(defmt::Format))]`. The check at the bottom lists every
//! public type of the crate so that the cross build with `--features defmt` fails when one
//! loses its `Format`; `tests/defmt_coverage.rs` fails when a new public type is not listed.

use defmt::{write, Format, Formatter};

use crate::backend::embedded::{
    EmbeddedBackendResources, EMBEDDED_MAP_KEYFRAMES, EMBEDDED_MAP_LANDMARKS,
    EMBEDDED_MAP_OBSERVATIONS,
};
use crate::backend::{
    AssociationScratch, Backend, BackendScratch, LoopCloser, LoopScratch, WindowScratch,
};
use crate::features::extractor::Extractor;
use crate::features::grid::CandidateBuffer;
use crate::geometry::fundamental::Fundamental;
use crate::geometry::se3::Pose;
use crate::image::{DepthView, FrameAccess, ImageView, ImageViewMut, Pyramid};
use crate::map::file::{MapReader, MapWriter, Section, SectionReader};
use crate::map::keyframe_map::{KeyframeMap, KeyframeRecord};
use crate::map::octree::{Leaves, Octree, SliceSink, UpdateSet};
use crate::object::corners::CornerScratch;
use crate::object::tracker::ObjectSlot;
use crate::object::{ObjectResources, ObjectTracker, TemplateRedetector};
use crate::optim::bundle::LocalBundle;
use crate::optim::pose_graph::{Edge, PoseGraph};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::dynamic::{DynamicState, GridCandidates, VotingScratch};
use crate::tracking::keyframe::{Keyframe, Keyframes};
use crate::tracking::resources::TrackerResources;
use crate::tracking::Tracker;

/// Rows of a 3x3 matrix.
fn rows(m: &nalgebra::Matrix3<f32>) -> [[f32; 3]; 3] {
    [
        [m.m11, m.m12, m.m13],
        [m.m21, m.m22, m.m23],
        [m.m31, m.m32, m.m33],
    ]
}

impl Format for Pose {
    fn format(&self, f: Formatter<'_>) {
        let t = &self.translation;
        write!(
            f,
            "Pose {{ rotation: {}, translation: {} }}",
            rows(self.rotation.matrix()),
            [t.x, t.y, t.z]
        );
    }
}

impl Format for Edge {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "Edge {{ {} -> {}, from_from_to: {}, weights: {} m^-2, {} rad^-2 }}",
            self.from, self.to, self.from_from_to, self.translation_weight, self.rotation_weight
        );
    }
}

impl<const V: usize, const E: usize> Format for PoseGraph<V, E> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "PoseGraph {{ {}/{} vertices, {}/{} edges }}",
            self.len(),
            V,
            self.edge_count(),
            E
        );
    }
}

impl Format for Fundamental {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "Fundamental({})", rows(&self.0));
    }
}

impl Format for ImageView<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "ImageView {{ {}x{}, stride {} }}",
            self.width(),
            self.height(),
            self.stride()
        );
    }
}

impl Format for ImageViewMut<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "ImageViewMut {{ {}x{}, stride {} }}",
            self.width(),
            self.height(),
            self.stride()
        );
    }
}

impl Format for DepthView<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "DepthView {{ {}x{}, {} units/m }}",
            self.width(),
            self.height(),
            self.units_per_metre()
        );
    }
}

impl<F: FrameAccess> Format for Pyramid<'_, F> {
    fn format(&self, f: Formatter<'_>) {
        let (w, h) = self.level_size(0).unwrap_or((0, 0));
        write!(
            f,
            "Pyramid {{ {} levels from {}x{}, scale {} }}",
            self.levels(),
            w,
            h,
            self.scale()
        );
    }
}

impl<const C: usize> Format for Extractor<C> {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "Extractor {{ candidate capacity {} }}", C);
    }
}

impl<const C: usize> Format for CandidateBuffer<C> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "CandidateBuffer {{ {}/{}, {} }}",
            self.as_slice().len(),
            C,
            self.stats()
        );
    }
}

impl<const N: usize> Format for Keyframe<N> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "Keyframe {{ frame {}, {} points, world_from_camera: {} }}",
            self.frame,
            self.points.len(),
            self.world_from_camera
        );
    }
}

impl<const N: usize, const K: usize> Format for Keyframes<N, K> {
    fn format(&self, f: Formatter<'_>) {
        let last = self.newest().map(|k| k.frame);
        write!(
            f,
            "Keyframes {{ {}/{}, newest from frame {} }}",
            self.len(),
            K,
            last
        );
    }
}

impl<const N: usize> Format for CorrespondenceSet<N> {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "CorrespondenceSet {{ {}/{} points }}", self.len(), N);
    }
}

impl<const N: usize, const K: usize, const C: usize, S> Format for TrackerResources<N, K, C, S> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "TrackerResources {{ N {}, K {}, C {}, {} pixel storage bytes }}",
            N,
            K,
            C,
            core::mem::size_of::<S>()
        );
    }
}

impl<const P: usize, const L: usize, const O: usize> Format for LocalBundle<P, L, O> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "LocalBundle {{ {}/{} poses, {}/{} points, {}/{} observations }}",
            self.pose_count(),
            P,
            self.point_count(),
            L,
            self.observation_count(),
            O
        );
    }
}

impl Format for CornerScratch {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "CornerScratch");
    }
}

impl<const M: usize> Format for TemplateRedetector<M> {
    fn format(&self, f: Formatter<'_>) {
        let learnt = (0..M).filter(|&i| self.has_template(i)).count();
        write!(f, "TemplateRedetector {{ {}/{} templates }}", learnt, M);
    }
}

impl<const N: usize> Format for ObjectSlot<N> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "ObjectSlot {{ {} corners of {} }}",
            self.corner_count(),
            N
        );
    }
}

impl<const N: usize, const M: usize, S> Format for ObjectResources<N, M, S> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "ObjectResources {{ N {}, M {}, {} pixel storage bytes }}",
            N,
            M,
            core::mem::size_of::<S>()
        );
    }
}

impl<const N: usize, const M: usize, F: FrameAccess> Format for ObjectTracker<'_, N, M, F> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "ObjectTracker {{ frame {}, {} objects }}",
            self.frame(),
            M
        );
    }
}

impl<const N: usize, const K: usize, const C: usize, F: FrameAccess> Format
    for Tracker<'_, N, K, C, F>
{
    fn format(&self, f: Formatter<'_>) {
        let last = self.keyframes().last().map(|k| k.frame);
        write!(
            f,
            "Tracker {{ {}, {}/{} keyframes, last keyframe {} }}",
            self.state(),
            self.keyframes().count(),
            K,
            last
        );
    }
}

impl Format for Octree<'_> {
    fn format(&self, f: Formatter<'_>) {
        let s = self.stats();
        write!(
            f,
            "Octree {{ {} m, {} nodes, {} of {} pool bytes, {} refused }}",
            self.resolution(),
            s.nodes,
            s.pool_bytes_used,
            s.pool_bytes_capacity,
            s.refused_updates
        );
    }
}

impl Format for UpdateSet<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "UpdateSet {{ {} cells, limit {} }}",
            self.len(),
            self.limit()
        );
    }
}

impl Format for Leaves<'_, '_> {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "Leaves");
    }
}

impl Format for SliceSink<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "SliceSink {{ {} bytes written }}", self.written().len());
    }
}

impl Format for MapWriter<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "MapWriter {{ {} bytes written }}", self.bytes_used());
    }
}

impl Format for MapReader<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "MapReader {{ version {}, {} bytes, {} sections }}",
            self.version(),
            self.file_len(),
            self.section_count()
        );
    }
}

impl Format for Section<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "Section {{ tag {=[u8]:a}, {} records, {} bytes }}",
            &self.tag[..],
            self.records,
            self.bytes().len()
        );
    }
}

impl Format for SectionReader<'_> {
    fn format(&self, f: Formatter<'_>) {
        let tag = self.tag();
        write!(
            f,
            "SectionReader {{ tag {=[u8]:a}, at {}, {} left }}",
            &tag[..],
            self.position(),
            self.remaining()
        );
    }
}

impl<const N: usize> Format for VotingScratch<N> {
    fn format(&self, f: Formatter) {
        write!(f, "VotingScratch {{ capacity: {} }}", N)
    }
}

impl<const N: usize> Format for GridCandidates<N> {
    fn format(&self, f: Formatter) {
        write!(f, "GridCandidates {{ candidates: {} }}", self.len())
    }
}

impl<const N: usize> Format for DynamicState<N> {
    fn format(&self, f: Formatter) {
        write!(
            f,
            "DynamicState {{ recorded: {}, cells marked: {} }}",
            self.record().len(),
            self.cells().marked()
        )
    }
}

impl Format for KeyframeRecord {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "KeyframeRecord {{ id {}, frame {}, {} observations, world_from_camera: {} }}",
            self.id, self.frame, self.observations, self.world_from_camera
        );
    }
}

impl Format for KeyframeMap<'_> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "KeyframeMap {{ {} keyframes, {} landmarks, {} observations }}",
            self.len(),
            self.landmark_count(),
            self.observation_count()
        );
    }
}

impl<const M: usize> Format for LoopScratch<M> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "LoopScratch {{ {}/{} pool, {}/{} matches }}",
            self.pool_len(),
            M,
            self.match_count(),
            M
        );
    }
}

impl<const N: usize> Format for AssociationScratch<N> {
    fn format(&self, f: Formatter<'_>) {
        write!(f, "AssociationScratch {{ {} points }}", self.depths().len());
    }
}

impl<const O: usize> Format for WindowScratch<O> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "WindowScratch {{ {} keyframes }}",
            self.keyframes().len()
        );
    }
}

impl<const N: usize, const P: usize, const L: usize, const O: usize> Format
    for BackendScratch<N, P, L, O>
{
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "BackendScratch {{ poses {}, points {}, observations {} }}",
            P, L, O
        );
    }
}

impl<const N: usize, const P: usize, const L: usize, const O: usize> Format
    for Backend<'_, N, P, L, O>
{
    fn format(&self, f: Formatter<'_>) {
        write!(f, "Backend {{ map: {} }}", self.map());
    }
}

impl Format for EmbeddedBackendResources {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "EmbeddedBackendResources {{ keyframes {}, landmarks {}, observations {} }}",
            EMBEDDED_MAP_KEYFRAMES, EMBEDDED_MAP_LANDMARKS, EMBEDDED_MAP_OBSERVATIONS
        );
    }
}

impl<const V: usize, const E: usize, const M: usize> Format for LoopCloser<V, E, M> {
    fn format(&self, f: Formatter<'_>) {
        write!(
            f,
            "LoopCloser {{ state: {}, keyframes {}, edges {} }}",
            self.state, V, E
        );
    }
}

/// Compile-time check that every public type of the crate implements `Format`.
#[allow(dead_code)]
fn every_public_type_is_format() {
    fn is_format<T: Format + ?Sized>() {}
    use crate::*;
    #[cfg(feature = "conformance")]
    {
        is_format::<conformance::Fnv1a>();
        is_format::<conformance::FrameChecksums>();
        is_format::<conformance::FrameReport<'static>>();
        is_format::<conformance::ObjectReport<'static>>();
        is_format::<conformance::BackendKeyframeReport<'static, 'static>>();
        is_format::<conformance::MapReport<'static, 'static>>();
        is_format::<conformance::MapKeyframeLine<'static>>();
        is_format::<conformance::smoke::SmokeResult>();
    }
    is_format::<config::LkConfig>();
    is_format::<config::PyramidConfig>();
    is_format::<config::FastConfig>();
    is_format::<config::CornerRanking>();
    is_format::<config::ExtractorConfig>();
    is_format::<error::Error>();
    is_format::<features::Keypoint>();
    is_format::<features::brief::Descriptor>();
    is_format::<features::extractor::ExtractStats>();
    is_format::<features::extractor::Extractor<4>>();
    is_format::<features::fast::FastCorner>();
    is_format::<features::fast::FastKernel>();
    is_format::<features::grid::Candidate>();
    is_format::<features::grid::SpreadStats>();
    is_format::<features::grid::CandidateBuffer<4>>();
    is_format::<features::matcher::MatchConfig>();
    is_format::<flow::lk::TrackStatus>();
    is_format::<flow::lk::TrackedPoint>();
    is_format::<geometry::Point2>();
    is_format::<geometry::camera::PinholeCamera>();
    is_format::<geometry::camera::Distortion>();
    is_format::<geometry::fundamental::Fundamental>();
    is_format::<geometry::homography::Homography>();
    is_format::<geometry::homography::RansacConfig>();
    is_format::<geometry::pnp::PnpConfig>();
    is_format::<geometry::pnp::PnpResult>();
    is_format::<geometry::se3::Pose>();
    is_format::<geometry::essential::RecoveredPose>();
    is_format::<geometry::triangulate::Triangulated>();
    is_format::<geometry::triangulate::TriangulationConfig>();
    is_format::<geometry::triangulate::TriangulationFailure>();
    is_format::<image::ImageView<'static>>();
    is_format::<image::ImageViewMut<'static>>();
    is_format::<image::DepthView<'static>>();
    is_format::<image::Pyramid<'static>>();
    is_format::<image::Pyramid<'static, image::InPlace>>();
    is_format::<image::Copied>();
    is_format::<image::InPlace>();
    is_format::<image::Frame<'static>>();
    is_format::<geometry::random::XorShift32>();
    is_format::<config::OctreeConfig>();
    is_format::<map::octree::Key>();
    is_format::<map::octree::Occupancy>();
    is_format::<map::octree::RayCast>();
    is_format::<map::octree::Leaf>();
    is_format::<map::octree::Leaves<'static, 'static>>();
    is_format::<map::octree::OctreeStats>();
    is_format::<map::octree::Octree<'static>>();
    is_format::<map::octree::ScanReport>();
    is_format::<map::octree::UpdateSet<'static>>();
    is_format::<map::octree::SliceSink<'static>>();
    is_format::<map::file::Crc32>();
    is_format::<map::file::MapFileError>();
    is_format::<map::file::MapWriter<'static>>();
    is_format::<map::file::MapReader<'static>>();
    is_format::<map::file::Section<'static>>();
    is_format::<map::file::SectionReader<'static>>();
    is_format::<map::keyframe_map::KeyframeRecord>();
    is_format::<map::keyframe_map::CredibilityHistory>();
    is_format::<map::keyframe_map::Landmark>();
    is_format::<map::keyframe_map::MapObservation>();
    is_format::<map::keyframe_map::NewObservation>();
    is_format::<map::keyframe_map::MapStats>();
    is_format::<map::keyframe_map::InsertReport>();
    is_format::<map::keyframe_map::KeyframeMap<'static>>();
    is_format::<map::keyframe_map::persist::LoadReport>();
    is_format::<backend::AssociationConfig>();
    is_format::<backend::AssociationScratch<4>>();
    is_format::<backend::WindowConfig>();
    is_format::<backend::LocalBaReport>();
    is_format::<backend::WindowScratch<4>>();
    is_format::<backend::BackendMode>();
    is_format::<backend::BackendConfig>();
    is_format::<backend::BackendReport>();
    is_format::<backend::BackendTimes>();
    is_format::<backend::embedded::EmbeddedBackendResources>();
    is_format::<backend::BackendScratch<4, 2, 4, 8>>();
    is_format::<backend::Backend<'static, 4, 2, 4, 8>>();
    is_format::<sensor::DepthFormat>();
    is_format::<sensor::FrameInfo>();
    is_format::<sensor::Buffer>();
    is_format::<sensor::memory::MemoryError>();
    is_format::<sensor::memory::RecordingHeader>();
    is_format::<sensor::memory::MemorySource<'static>>();
    is_format::<sensor::arducam::YuvOrder>();
    is_format::<sensor::arducam::Config>();
    is_format::<sensor::arducam::Error<u8, u8>>();
    is_format::<sensor::arducam::ChipId>();
    is_format::<sensor::arducam::ArduCamMini2mp<u8, u8, u8>>();
    is_format::<sensor::arducam::ov2640::Reg>();
    is_format::<sensor::NoClock>();
    is_format::<tracking::keyframe::KeyframePolicy>();
    is_format::<tracking::keyframe::KeyframeReason>();
    is_format::<tracking::keyframe::MapPoint>();
    is_format::<tracking::keyframe::Keyframe<4>>();
    is_format::<tracking::keyframe::Keyframes<4, 2>>();
    is_format::<tracking::keyframe::KeyframeSource<'static, 'static, image::Copied>>();
    is_format::<tracking::config::GeometricGate>();
    is_format::<tracking::config::TrackerConfig>();
    is_format::<tracking::monocular::MonocularConfig>();
    is_format::<tracking::monocular::InitialisationWait>();
    is_format::<tracking::correspondence::CorrespondenceSet<4>>();
    is_format::<tracking::output::TrackingState>();
    is_format::<tracking::output::StageCounts>();
    is_format::<tracking::dynamic::DynamicRejectionConfig>();
    is_format::<tracking::dynamic::FundamentalSummary>();
    is_format::<tracking::dynamic::DynamicState<4>>();
    is_format::<tracking::dynamic::cells::DynamicCells>();
    is_format::<tracking::dynamic::grid::GridSamplingConfig>();
    is_format::<tracking::dynamic::grid::GridCandidates<4>>();
    is_format::<tracking::dynamic::prior::NoPrior>();
    is_format::<tracking::dynamic::prior::MaskPrior<'static>>();
    is_format::<tracking::dynamic::record::Fate>();
    is_format::<tracking::dynamic::record::PointFate>();
    is_format::<tracking::dynamic::voting::VotingConfig>();
    is_format::<tracking::dynamic::voting::VotingSummary>();
    is_format::<tracking::dynamic::voting::VotingScratch<4>>();
    is_format::<tracking::dynamic::voting::PointNoise>();
    is_format::<tracking::dynamic::voting::VotingInput<'static>>();
    is_format::<geometry::ransac::RansacRun<geometry::fundamental::Fundamental>>();
    is_format::<tracking::output::StageTimes>();
    is_format::<tracking::output::FrameOutput>();
    is_format::<tracking::predict::MotionModel>();
    is_format::<tracking::plausibility::PlausibilityConfig>();
    is_format::<tracking::plausibility::Implausible>();
    is_format::<tracking::plausibility::PoseCheck>();
    is_format::<tracking::plausibility::CheckInput<'static, 'static, 4>>();
    is_format::<tracking::relocalise::Relocalisation>();
    is_format::<tracking::relocalise::RelocaliseParams<'static>>();
    is_format::<tracking::resources::TrackerResources<4, 2, 4, [u8; 0]>>();
    is_format::<tracking::Tracker<'static, 4, 2, 4>>();
    is_format::<object::config::ObjectConfig>();
    is_format::<object::corners::CornerConfig>();
    is_format::<object::corners::CornerScratch>();
    is_format::<object::detector::ObjectBox>();
    is_format::<object::detector::PixelRect>();
    is_format::<object::detector::NoDetector>();
    is_format::<object::detector::BoxList<'static>>();
    is_format::<object::pose::DepthEdgeConfig>();
    is_format::<object::pose::PoseTrust>();
    is_format::<object::pose::ObjectPoseConfig>();
    is_format::<object::pose::ObjectPose>();
    is_format::<optim::bundle::Observation>();
    is_format::<optim::bundle::CredibilityConfig>();
    is_format::<optim::bundle::Weights>();
    is_format::<optim::bundle::BundleConfig>();
    is_format::<optim::bundle::Termination>();
    is_format::<optim::bundle::BundleReport>();
    is_format::<optim::bundle::LocalBundle<2, 2, 2>>();
    is_format::<object::redetect::RedetectConfig>();
    is_format::<object::redetect::TemplateRedetector<2>>();
    is_format::<object::repurify::RepurifyConfig>();
    is_format::<object::repurify::Refine>();
    is_format::<object::repurify::Repurified>();
    is_format::<object::similarity::Similarity>();
    is_format::<object::similarity::SimilarityFit>();
    is_format::<object::tracker::ObjectState>();
    is_format::<object::tracker::TrackedCorner>();
    is_format::<object::tracker::ObjectSlot<4>>();
    is_format::<object::tracker::ObjectOutput>();
    is_format::<object::tracker::ObjectResources<4, 2, [u8; 0]>>();
    is_format::<object::tracker::ObjectTracker<'static, 4, 2>>();
    is_format::<object::tracker::ObjectTracker<'static, 4, 2, crate::image::InPlace>>();
    is_format::<optim::pose_graph::Edge>();
    is_format::<optim::pose_graph::PoseGraphConfig>();
    is_format::<optim::pose_graph::PoseGraphStop>();
    is_format::<optim::pose_graph::PoseGraphReport>();
    is_format::<optim::pose_graph::PoseGraph<4, 4>>();
    is_format::<backend::LoopConfig>();
    is_format::<backend::LoopReport>();
    is_format::<backend::MapRelocaliseReport>();
    is_format::<backend::RelocaliseConfig>();
    is_format::<backend::LoopState>();
    is_format::<backend::LoopScratch<4>>();
    is_format::<backend::LoopCloser<4, 4, 4>>();
}
