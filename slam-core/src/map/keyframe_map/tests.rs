//! Tests of the keyframe map against brute-force counts.

use super::*;
use std::vec;
use std::vec::Vec as StdVec;

/// Storage of a map in the tests: keyframes, landmarks, observations.
pub(super) struct Storage {
    pub(super) k: StdVec<KeyframeRecord>,
    pub(super) l: StdVec<Landmark>,
    pub(super) o: StdVec<MapObservation>,
}

/// Storage for `k` keyframes, `l` landmarks and `o` observations.
pub(super) fn storage(k: usize, l: usize, o: usize) -> Storage {
    Storage {
        k: vec![KeyframeRecord::EMPTY; k],
        l: vec![Landmark::EMPTY; l],
        o: vec![MapObservation::EMPTY; o],
    }
}

fn point(landmark: Option<u32>, i: usize) -> NewObservation {
    NewObservation {
        landmark,
        world: [i as f32, 0.0, 1.0],
        pixel: [i as f32, 1.0],
        depth_m: 1.0,
        level: 0,
        descriptor: Descriptor([i as u32; 8]),
        dynamic_probability: U0F8::ZERO,
    }
}

/// Landmark slots of keyframe `id`'s observations.
fn landmarks_of(map: &KeyframeMap<'_>, id: u32) -> StdVec<u32> {
    map.observations_of(id).map(|o| o.landmark).collect()
}

#[test]
fn covisibility_matches_brute_force_counts() {
    let mut s = storage(8, 200, 400);
    let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
    // Keyframe 0: 20 new landmarks.
    map.insert_keyframe(0, Pose::IDENTITY, (0..20).map(|i| point(None, i)))
        .unwrap();
    let k0 = landmarks_of(&map, 0);
    // Keyframe 1: sees 0's first 12, plus 8 new; one point claims a landmark twice.
    let pts: StdVec<_> = (0..12)
        .map(|i| point(Some(k0[i]), i))
        .chain((0..8).map(|i| point(None, 100 + i)))
        .chain([point(Some(k0[0]), 999)])
        .collect();
    let r = map
        .insert_keyframe(5, Pose::IDENTITY, pts.into_iter())
        .unwrap();
    assert_eq!((r.associated, r.created, r.refused), (12, 9, 0));
    let k1 = landmarks_of(&map, 1);
    // Keyframe 2: 5 of 0's last 8, and 6 of 1's new ones.
    let pts: StdVec<_> = (15..20)
        .map(|i| point(Some(k0[i]), i))
        .chain((12..18).map(|i| point(Some(k1[i]), i)))
        .collect();
    map.insert_keyframe(9, Pose::IDENTITY, pts.into_iter())
        .unwrap();
    for id in 0..3u32 {
        let mut out: heapless::Vec<(u32, u16), 8> = heapless::Vec::new();
        map.covisible(id, &mut out);
        let mine = landmarks_of(&map, id);
        let mut brute: StdVec<(u32, u16)> = (0..3u32)
            .filter(|&o| o != id)
            .map(|o| {
                let theirs = landmarks_of(&map, o);
                let c = mine
                    .iter()
                    .filter(|l| **l != NO_LANDMARK && theirs.contains(l))
                    .count();
                (o, c as u16)
            })
            .filter(|x| x.1 > 0)
            .collect();
        brute.sort_by(|a, b| b.1.cmp(&a.1).then(b.0.cmp(&a.0)));
        assert_eq!(out.as_slice(), brute.as_slice(), "keyframe {id}");
    }
    // Each landmark's observation count is the number of keyframes that see it.
    for (slot, l) in map.landmarks() {
        let seen = (0..3u32)
            .filter(|&k| landmarks_of(&map, k).contains(&slot))
            .count();
        assert_eq!(usize::from(l.observations), seen);
    }
    assert_eq!(map.landmark_count(), 20 + 9);
}

#[test]
fn retirement_frees_only_the_landmarks_left_unseen() {
    let mut s = storage(3, 100, 1000);
    let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
    map.insert_keyframe(0, Pose::IDENTITY, (0..10).map(|i| point(None, i)))
        .unwrap();
    let k0 = landmarks_of(&map, 0);
    // Keyframe 1 keeps 4 of 0's landmarks.
    let pts: StdVec<_> = (0..4).map(|i| point(Some(k0[i]), i)).collect();
    map.insert_keyframe(1, Pose::IDENTITY, pts.into_iter())
        .unwrap();
    map.insert_keyframe(2, Pose::IDENTITY, (0..3).map(|i| point(None, i)))
        .unwrap();
    assert_eq!(map.landmark_count(), 13);
    // The ring holds 3: the fourth retires keyframe 0, freeing its 6 unshared landmarks.
    let r = map
        .insert_keyframe(3, Pose::IDENTITY, (0..2).map(|i| point(None, i)))
        .unwrap();
    assert_eq!(r.retired, 1);
    assert_eq!(map.oldest_id(), Some(1));
    assert_eq!(map.landmark_count(), 13 - 6 + 2);
    for &l in &k0[..4] {
        assert_eq!(map.landmark(l).map(|l| l.observations), Some(1));
    }
    for &l in &k0[4..] {
        assert!(map.landmark(l).is_none());
    }
    let st = map.stats();
    assert_eq!((st.keyframes_retired, st.landmarks_freed), (1, 6));
    assert_eq!(map.observation_count(), 4 + 3 + 2);
}

#[test]
fn full_storage_refuses_and_counts() {
    // 12 landmark slots, 25 observations: the third keyframe of 10 points retires the first
    // for room in the observation ring.
    let mut s = storage(4, 12, 25);
    let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
    map.insert_keyframe(0, Pose::IDENTITY, (0..10).map(|i| point(None, i)))
        .unwrap();
    let r = map
        .insert_keyframe(1, Pose::IDENTITY, (0..10).map(|i| point(None, i)))
        .unwrap();
    assert_eq!((r.created, r.refused), (2, 8));
    assert_eq!(map.stats().landmarks_refused, 8);
    let r = map
        .insert_keyframe(2, Pose::IDENTITY, (0..10).map(|i| point(None, i)))
        .unwrap();
    assert_eq!(r.retired, 1);
    assert_eq!(r.created, 10);
    assert!(map.observation_count() <= 25);
    // Too many points for any map: an error, nothing changed.
    let before = map.len();
    assert!(map
        .insert_keyframe(3, Pose::IDENTITY, (0..26).map(|i| point(None, i)))
        .is_err());
    assert_eq!(map.len(), before);
    // Bad storage.
    let mut e = storage(0, 1, 1);
    assert!(KeyframeMap::new(&mut e.k, &mut e.l, &mut e.o).is_err());
}

#[test]
fn detach_and_fuse_keep_counts_consistent() {
    let mut s = storage(8, 100, 100);
    let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
    map.insert_keyframe(0, Pose::IDENTITY, (0..5).map(|i| point(None, i)))
        .unwrap();
    let k0 = landmarks_of(&map, 0);
    let pts: StdVec<_> = (0..5).map(|i| point(Some(k0[i]), i)).collect();
    map.insert_keyframe(1, Pose::IDENTITY, pts.into_iter())
        .unwrap();
    // Detach keyframe 1's point 2: a landmark of its own.
    assert!(map.detach(1, 2, [9.0, 9.0, 9.0]));
    let own = map.observation(1, 2).unwrap().landmark;
    assert_ne!(own, k0[2]);
    assert_eq!(map.landmark(own).unwrap().world, [9.0, 9.0, 9.0]);
    assert_eq!(map.landmark(k0[2]).unwrap().observations, 1);
    // A landmark of its own cannot be detached again.
    assert!(!map.detach(1, 2, [0.0; 3]));
    // Keyframe 2 sees a new landmark that is keyframe 0's point 3 found again.
    map.insert_keyframe(2, Pose::IDENTITY, (0..1).map(|i| point(None, 50 + i)))
        .unwrap();
    let dup = map.observation(2, 0).unwrap().landmark;
    assert_eq!(map.fuse(k0[3], dup), 1);
    assert!(map.landmark(dup).is_none());
    assert_eq!(map.landmark(k0[3]).unwrap().observations, 3);
    // Fusing into a landmark a keyframe already sees detaches there instead of doubling it:
    // keyframes 0 and 1 see both, keyframe 2 only the dropped one.
    assert_eq!(map.fuse(k0[4], k0[3]), 1);
    assert_eq!(map.landmark(k0[4]).unwrap().observations, 3);
    assert_eq!(map.observation(0, 3).unwrap().landmark, NO_LANDMARK);
    assert_eq!(map.observation(2, 0).unwrap().landmark, k0[4]);
    let total: usize = map
        .landmarks()
        .map(|(_, l)| usize::from(l.observations))
        .sum();
    let attached = (0..3u32)
        .flat_map(|k| landmarks_of(&map, k))
        .filter(|&l| l != NO_LANDMARK)
        .count();
    assert_eq!(total, attached);
}
