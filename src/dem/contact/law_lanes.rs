//! The contact law for a batch of contacts whose geometry and kinematics
//! are already known (the particle–wall contacts), in SIMD lanes.
//!
//! Each contact's kinematics, law and tangential spring are copied into
//! the lanes component by component (structure of arrays); one loop of
//! fixed length runs [`hertz_mindlin`](super::hertz_mindlin::hertz_mindlin) on every lane — the compiler
//! vectorises it, four contacts per instruction with AVX2 — and each lane
//! hands back its force and new spring. A lane gives the scalar law's
//! result bit for bit (the same IEEE operations; Rust never contracts a
//! product and a sum into an FMA). The energy audit needs more of each
//! contact than the lanes keep, so a run with the audit on takes the
//! scalar law.

use super::hertz_mindlin::ContactForce;
use super::hertz_mindlin::ContactKinematics;
use crate::dem::lanes::{
    get, hertz_mindlin_on_lane, put, Column, Columns3, ForceColumns, LawColumns,
};
use crate::dem::material::PairLaw;
use nalgebra::Vector3;

/// Contacts per batch (≈ 7 kB of lanes).
pub const LAW_LANES: usize = 32;

type Lane = Column<LAW_LANES>;
type Lane3 = Columns3<LAW_LANES>;

/// What the law returns for one lane.
#[derive(Clone, Copy, Debug)]
pub struct LaneForce {
    /// Force on A (N).
    pub force: Vector3<f64>,
    /// Normal and tangential magnitudes (N), Hertz tangent stiffness (N/m).
    pub normal_force: f64,
    pub tangential_force: f64,
    pub normal_stiffness: f64,
    /// The new tangential spring (N).
    pub spring: Vector3<f64>,
}

impl LaneForce {
    /// The scalar law's answer `f` with the new spring `spring`.
    #[inline(always)]
    pub fn of(f: &ContactForce, spring: Vector3<f64>) -> Self {
        LaneForce {
            force: f.force,
            normal_force: f.normal_force,
            tangential_force: f.tangential_force,
            normal_stiffness: f.normal_stiffness,
            spring,
        }
    }
}

/// The kinematics, laws and springs of a batch; lanes not in use hold
/// zeros or an earlier contact, computed and ignored (a loop of fixed
/// length vectorises).
#[derive(Clone)]
pub struct LawLanes {
    count: usize,
    overlap: Lane,
    normal: Lane3,
    relative_velocity: Lane3,
    radius_effective: Lane,
    mass_effective: Lane,
    law: LawColumns<LAW_LANES>,
    /// In: the spring of the last step; out: the new one (N).
    spring: Lane3,
    law_force: ForceColumns<LAW_LANES>,
}

impl Default for LawLanes {
    fn default() -> Self {
        let lane = [0.0; LAW_LANES];
        LawLanes {
            count: 0,
            overlap: lane,
            normal: [lane; 3],
            relative_velocity: [lane; 3],
            radius_effective: lane,
            mass_effective: lane,
            law: LawColumns::default(),
            spring: [lane; 3],
            law_force: ForceColumns::default(),
        }
    }
}

impl LawLanes {
    /// Lanes in use.
    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    pub fn is_full(&self) -> bool {
        self.count == LAW_LANES
    }

    /// Empty the batch.
    pub fn clear(&mut self) {
        self.count = 0;
    }

    /// Add a contact (kinematics `k`, law `law`, last spring `spring`); its
    /// lane. The batch must not be full. `k.previous_overlap` is not kept:
    /// only the energy audit reads it.
    #[inline(always)]
    pub fn load(&mut self, k: &ContactKinematics, law: &PairLaw, spring: &Vector3<f64>) -> usize {
        let lane = self.count;
        self.overlap[lane] = k.overlap;
        put(&mut self.normal, lane, k.normal);
        put(&mut self.relative_velocity, lane, k.relative_velocity);
        self.radius_effective[lane] = k.radius_effective;
        self.mass_effective[lane] = k.mass_effective;
        self.law.put(lane, law);
        put(&mut self.spring, lane, *spring);
        self.count += 1;
        lane
    }

    /// The law on every lane, time step `dt` (s); with AVX2 four lanes to
    /// an instruction (the same bits).
    pub fn run(&mut self, dt: f64) {
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            // SAFETY: the CPU has AVX2, checked on the line above.
            unsafe { self.run_avx2(dt) };
            return;
        }
        self.run_portable(dt);
    }

    /// [`run`](Self::run) compiled for the target's baseline.
    pub fn run_portable(&mut self, dt: f64) {
        self.lanes(dt);
    }

    /// [`run`](Self::run) compiled with AVX2 (no FMA).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn run_avx2(&mut self, dt: f64) {
        self.lanes(dt);
    }

    #[inline(always)]
    fn lanes(&mut self, dt: f64) {
        for lane in 0..LAW_LANES {
            let kinematics = ContactKinematics {
                overlap: self.overlap[lane],
                normal: get(&self.normal, lane),
                relative_velocity: get(&self.relative_velocity, lane),
                radius_effective: self.radius_effective[lane],
                mass_effective: self.mass_effective[lane],
                previous_overlap: 0.0,
            };
            let columns = (&self.law, &mut self.spring);
            hertz_mindlin_on_lane::<LAW_LANES, true>(
                lane,
                &kinematics,
                columns,
                &mut self.law_force,
                dt,
            );
        }
    }

    /// What the law gave lane `lane`.
    #[inline(always)]
    pub fn result(&self, lane: usize) -> LaneForce {
        let out = &self.law_force;
        LaneForce {
            force: get(&out.force, lane),
            normal_force: out.normal_force[lane],
            tangential_force: out.tangential_force[lane],
            normal_stiffness: out.normal_stiffness[lane],
            spring: get(&self.spring, lane),
        }
    }
}
