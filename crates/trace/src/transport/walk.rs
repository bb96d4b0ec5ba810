//! The one walk over the geometry (physics §2.2, §2.4, §2.6), shared by both
//! modes: flight in the cap → cap exit (floor contact, or a Fresnel
//! interface) → air → cap entry → die, substrate or escape; a box die is met
//! from the binder (gap 0) or from the air (under a gap). What travels is
//! a [`Carrier`] — a mono photon ([`super::mono`]) or a poly packet
//! ([`super::poly`]) — which answers the questions whose answer depends on
//! its spectrum: its flight coefficient, the index it sees at an interface,
//! whether it survives a reflector, what a collision does, and what it
//! carries out when it escapes. [`Transport::walk`] is generic over it and
//! monomorphised per mode, so the trait costs no call.
//!
//! Both modes draw their random numbers in the same places of the walk;
//! a carrier draws its own only inside the methods below.

use geometry::{CupExit, DVec3, Hit, SurfaceTag};

use crate::fresnel::{self, Interaction};
use crate::kernels::{cosine_hemisphere_about, cosine_hemisphere_up};
use crate::rng::Rng;
use crate::setup::WallFinish;
use crate::tally::reweight::PhotonEnd;
use crate::tally::{BatchTally, Bucket, Carried, EventKind, ExitFace};

use super::Transport;

/// Where a photon is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Region {
    /// In the binder of the cap.
    Cap,
    /// In the air around it (n = 1).
    Air,
}

/// A reflector: Lambertian on the floor plane z = 0 (die, substrate), or
/// the reflector cup's wall (specular or Lambertian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Reflector {
    Die,
    Substrate,
    Wall,
}

impl Reflector {
    /// The bucket of a photon the reflector absorbs.
    #[inline]
    fn absorbed(self) -> Bucket {
        match self {
            Reflector::Die => Bucket::AbsorbedDie,
            Reflector::Substrate => Bucket::AbsorbedSubstrate,
            Reflector::Wall => Bucket::AbsorbedReflector,
        }
    }
}

/// What a real or tentative collision in the medium did.
#[derive(Debug, Clone, Copy)]
pub(super) enum Collision {
    /// A real collision the carrier survived, leaving in this direction
    /// (counted as an event).
    Deflected(DVec3),
    /// A null collision (poly spectral tracking): same direction, no event.
    Null,
    /// The carrier ended in this bucket.
    Ended(Bucket),
}

/// What moves through the walk: a mono photon or a poly packet. Every
/// method may draw from `rng`; the walk calls them in a fixed order.
pub(super) trait Carrier {
    /// The coefficient of the free-flight draw −ln ξ / μ, 1/mm (0: no
    /// collision ever).
    fn flight_coefficient(&self, tr: &Transport) -> f64;
    /// The binder index the carrier sees at an interface.
    fn index(&mut self, tr: &Transport, rng: &mut Rng) -> f64;
    /// Whether the carrier survives a bounce off `reflector` (by roulette).
    fn survives(&mut self, tr: &Transport, reflector: Reflector, rng: &mut Rng) -> bool;
    /// The collision at the end of a flight inside the cap.
    fn collide(
        &mut self,
        tr: &Transport,
        dir: DVec3,
        rng: &mut Rng,
        out: &mut BatchTally,
    ) -> Collision;
    /// What the carrier brings to the tally when it escapes.
    fn carried(&self, tr: &Transport) -> Carried<'_>;
    /// Called where the carrier leaves the cap through its top face (a
    /// chance to prefetch the image pixel it will probably be tallied in).
    #[inline(always)]
    fn left_top(&self, _out: &BatchTally, _point: DVec3) {}
    /// A flight of `length_mm` inside the cap ended (at a collision or a
    /// surface): for a reweighting carrier, its particle optical depth.
    #[inline(always)]
    fn flew(&mut self, _tr: &Transport, _length_mm: f64) {}
    /// The carrier's story ended (after the tally recorded it): for a
    /// reweighting carrier, its weighted tallies.
    #[inline(always)]
    fn ended(&self, _out: &mut BatchTally, _end: PhotonEnd) {}
    /// The carrier escaped through `face` (leaving the top face at
    /// `top_exit`), after the tally recorded it: as [`Carrier::ended`].
    #[inline(always)]
    fn escaped(&self, _out: &mut BatchTally, _face: ExitFace, _top_exit: DVec3, _direction: DVec3) {
    }
}

/// Records the end of a carrier's story in `bucket` (absorbed, truncated).
#[inline(always)]
fn end<C: Carrier>(carrier: &C, out: &mut BatchTally, bucket: Bucket) {
    out.record_end(bucket);
    carrier.ended(out, PhotonEnd::Ended(bucket));
}

impl Transport {
    /// Moves `carrier`, started at `pos` in direction `dir` (already
    /// emitted), until it ends in exactly one bucket of `out`.
    #[inline(always)]
    pub(super) fn walk<C: Carrier>(
        &self,
        carrier: &mut C,
        pos: DVec3,
        mut dir: DVec3,
        rng: &mut Rng,
        out: &mut BatchTally,
    ) {
        let (mut region, mut pos) = self.start_region(pos, dir);
        let mut last_face = ExitFace::Bottom;
        let mut top_exit = DVec3::ZERO;
        let mut events: u64 = 0;
        loop {
            if events > self.max_events {
                end(carrier, out, Bucket::Truncated);
                return;
            }
            match region {
                Region::Cap => {
                    let mu = carrier.flight_coefficient(self);
                    let dist = if mu > 0.0 {
                        -rng.uniform_open0().ln() / mu
                    } else {
                        f64::INFINITY
                    };
                    if let Some(die) = &self.die_box_in_binder {
                        if let Some(hit) = die.box_entry(pos, dir, dist) {
                            // The binder fills around the box die: no interface.
                            carrier.flew(self, hit.t);
                            events += 1;
                            out.count_event(EventKind::Interface);
                            if !carrier.survives(self, Reflector::Die, rng) {
                                end(carrier, out, Bucket::AbsorbedDie);
                                return;
                            }
                            dir = cosine_hemisphere_about(hit.normal, rng);
                            pos = hit.point;
                            continue;
                        }
                    }
                    if let Some(hit) = self.cap.exit(pos, dir, dist) {
                        carrier.flew(self, hit.t);
                        events += 1;
                        out.count_event(EventKind::Interface);
                        if let Some(floor) = self.floor_under(&hit) {
                            // The binder touches the die or the substrate.
                            if !carrier.survives(self, floor, rng) {
                                end(carrier, out, floor.absorbed());
                                return;
                            }
                            dir = cosine_hemisphere_up(rng);
                            pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                            continue;
                        }
                        if self.on_wall(&hit) {
                            // The binder fills the cup: it touches the wall.
                            if !carrier.survives(self, Reflector::Wall, rng) {
                                end(carrier, out, Bucket::AbsorbedReflector);
                                return;
                            }
                            dir = self.wall_bounce(dir, hit.normal, rng);
                            pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                            continue;
                        }
                        let n1 = carrier.index(self, rng);
                        match fresnel::interact(dir, hit.normal, n1, 1.0, rng.uniform()) {
                            Interaction::Reflected(d) => dir = d,
                            Interaction::Refracted(d) => {
                                dir = d;
                                region = Region::Air;
                                last_face = face_of(&hit);
                                if last_face == ExitFace::Top {
                                    top_exit = hit.point;
                                    carrier.left_top(out, hit.point);
                                }
                            }
                        }
                        pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                        continue;
                    }
                    if !dist.is_finite() {
                        end(carrier, out, Bucket::Truncated);
                        return;
                    }
                    carrier.flew(self, dist);
                    pos += dist * dir;
                    match carrier.collide(self, dir, rng, out) {
                        Collision::Deflected(d) => {
                            events += 1;
                            dir = d;
                        }
                        Collision::Null => {}
                        Collision::Ended(bucket) => {
                            end(carrier, out, bucket);
                            return;
                        }
                    }
                }
                Region::Air => {
                    let t_plane = if dir.z < 0.0 {
                        -pos.z / dir.z
                    } else {
                        f64::INFINITY
                    };
                    // In a cup, the wall may come before the floor.
                    let wall_hit = match &self.wall {
                        Some(w) => match w.cup.exit(pos, dir) {
                            CupExit::Wall(h) => Some(h),
                            CupExit::Floor(_) | CupExit::Opening => None,
                        },
                        None => None,
                    };
                    let t_limit = wall_hit.map_or(t_plane, |h| h.t);
                    // A box die under the gap comes before the wall and the floor.
                    let die_hit = match &self.die_box_in_air {
                        Some(die) => die.box_entry(pos, dir, t_limit),
                        None => None,
                    };
                    let t_limit = die_hit.map_or(t_limit, |h| h.t);
                    if let Some(hit) = self.cap.entry(pos, dir, t_limit) {
                        if hit.normal.dot(dir) > 0.0 {
                            // Leaving without having entered: the photon is in
                            // fact inside (a safety net: a start inside a cap on
                            // the floor is decided by `start_region`).
                            region = Region::Cap;
                            continue;
                        }
                        events += 1;
                        out.count_event(EventKind::Interface);
                        let n2 = carrier.index(self, rng);
                        match fresnel::interact(dir, hit.normal, 1.0, n2, rng.uniform()) {
                            Interaction::Reflected(d) => dir = d,
                            Interaction::Refracted(d) => {
                                dir = d;
                                region = Region::Cap;
                            }
                        }
                        pos = self.cap.restart_origin(hit.point, hit.normal, dir);
                        continue;
                    }
                    // The die (nearer when both are met) or the wall.
                    let bounce = match (die_hit, wall_hit) {
                        (Some(h), _) => Some((Reflector::Die, h)),
                        (None, Some(h)) => Some((Reflector::Wall, h)),
                        (None, None) => None,
                    };
                    if let Some((reflector, h)) = bounce {
                        let survived = carrier.survives(self, reflector, rng);
                        events += 1;
                        out.count_event(EventKind::Interface);
                        if !survived {
                            end(carrier, out, reflector.absorbed());
                            return;
                        }
                        dir = match reflector {
                            Reflector::Wall => self.wall_bounce(dir, h.normal, rng),
                            _ => cosine_hemisphere_about(h.normal, rng),
                        };
                        pos = h.point;
                        continue;
                    }
                    // Down to the floor plane z = 0, or away for good.
                    let floor = if !t_plane.is_finite() {
                        None
                    } else {
                        let q = DVec3::new(pos.x + t_plane * dir.x, pos.y + t_plane * dir.y, 0.0);
                        if self.in_die(q) {
                            Some((Reflector::Die, q))
                        } else if self.substrate.is_some() {
                            Some((Reflector::Substrate, q))
                        } else {
                            // Nothing at z = 0 here: lost downward.
                            None
                        }
                    };
                    let Some((reflector, q)) = floor else {
                        out.record_escape(last_face, top_exit, dir, carrier.carried(self));
                        carrier.escaped(out, last_face, top_exit, dir);
                        return;
                    };
                    let survived = carrier.survives(self, reflector, rng);
                    events += 1;
                    out.count_event(EventKind::Interface);
                    if !survived {
                        end(carrier, out, reflector.absorbed());
                        return;
                    }
                    pos = q;
                    dir = cosine_hemisphere_up(rng);
                }
            }
        }
    }

    /// Whether a hit from inside the cap lies on the reflector wall (the
    /// side of a cap that fills the cup).
    #[inline]
    fn on_wall(&self, hit: &Hit) -> bool {
        match &self.wall {
            Some(w) => {
                w.cap_on_wall
                    && match hit.tag {
                        SurfaceTag::CapSide => true,
                        SurfaceTag::Surface => hit.normal.z.abs() < 0.999,
                        _ => false,
                    }
            }
            None => false,
        }
    }

    /// The direction after a bounce off the wall whose outward normal (out
    /// of the cup) is `n`: the mirror image of `dir`, or a cosine lobe
    /// about −n.
    #[inline]
    fn wall_bounce(&self, dir: DVec3, n: DVec3, rng: &mut Rng) -> DVec3 {
        let finish = self.wall.as_ref().map_or(WallFinish::Diffuse, |w| w.finish);
        match finish {
            WallFinish::Specular => {
                let d = dir - n * (2.0 * dir.dot(n));
                d * (1.5 - 0.5 * d.length_squared())
            }
            WallFinish::Diffuse => cosine_hemisphere_about(-n, rng),
        }
    }

    /// Whether a point of the floor plane lies on the die top.
    #[inline]
    fn in_die(&self, p: DVec3) -> bool {
        match &self.die {
            Some(d) => p.x.abs() <= 0.5 * d.size_mm[0] && p.y.abs() <= 0.5 * d.size_mm[1],
            None => false,
        }
    }

    /// What a photon inside the cap meets where it reaches the cap's bottom
    /// face on the floor plane z = 0 (gap 0): the die or the substrate,
    /// which the binder touches (no interface in between). `None` where the
    /// face is not on the floor, or nothing is under it (binder over air:
    /// an ordinary interface).
    #[inline]
    fn floor_under(&self, hit: &Hit) -> Option<Reflector> {
        if !self.cap_on_floor
            || hit.normal.z > -0.5
            || hit.point.z.abs() > crate::cap::FLOOR_TOLERANCE_MM
        {
            return None;
        }
        if self.in_die(hit.point) {
            Some(Reflector::Die)
        } else if self.substrate.is_some() {
            Some(Reflector::Substrate)
        } else {
            None
        }
    }

    /// Where a photon starts: emitted from z = 0 into the air gap, or, when
    /// the cap sits on the floor over the emitting point, straight into the
    /// binder (with its origin moved off the bottom face for a mesh cap).
    #[inline]
    fn start_region(&self, pos: DVec3, dir: DVec3) -> (Region, DVec3) {
        if self.cap.is_unbounded() {
            return (Region::Cap, pos);
        }
        if self.cap_on_floor
            && self
                .cap
                .contains(pos + DVec3::new(0.0, 0.0, crate::cap::FLOOR_TOLERANCE_MM))
        {
            return (Region::Cap, self.cap.restart_origin(pos, DVec3::NEG_Z, dir));
        }
        (Region::Air, pos)
    }
}

/// The cap face a hit lies on (by tag, or by the normal for an untagged
/// mesh face).
#[inline]
fn face_of(hit: &Hit) -> ExitFace {
    match hit.tag {
        SurfaceTag::CapTop => ExitFace::Top,
        SurfaceTag::CapSide => ExitFace::Side,
        SurfaceTag::CapBottom => ExitFace::Bottom,
        _ => {
            if hit.normal.z > 0.5 {
                ExitFace::Top
            } else if hit.normal.z < -0.5 {
                ExitFace::Bottom
            } else {
                ExitFace::Side
            }
        }
    }
}
