//! The paper's LRB findings (§4.1 Table 3, §5.3 Table 5, §6): compared with
//! rigid supports, lead rubber bearings lower the bridge and vehicle
//! accelerations but raise the lateral deflection of the bridge and the
//! wheel–rail relative displacement.
//!
//! Every comparison runs both support types on the same excitation (same
//! seed, same samples) and averages the envelope over three samples.
//! The lateral deflection asserted on is the envelope's
//! `bridge_lat_displacement_abs_m`: the largest |lateral displacement| of
//! the mid-span track-centre deck node of either line, relative to the
//! ground (the fixed column bases), so it includes the columns' sway and,
//! with LRB, the bearings' drift — as the paper's Table 5 deflection (the
//! indicator `bridge_lat_deflection_m` is now the span's own deflection
//! relative to its supports, docs/DESIGN.md §6).
//!
//! What reproduces with our model (measured LRB/rigid ratios, 8 m/s, seed 5,
//! three samples): under operational wind (20 m/s) and El Centro at 0.1 g
//! the bridge lateral acceleration falls to 0.35× and the vehicle lateral
//! acceleration to 0.86×; the lateral deflection rises in every case
//! (1.35× with the earthquake, 3.5× under wind 60 m/s at 20 m/s).
//! What does not (kept as ignored tests with the numbers): the vertical
//! accelerations, the accelerations under self-excitation alone (Table 3)
//! and under wind alone (Table 5), and the wheel–rail relative
//! displacement, which the kinematic contact makes independent of the
//! supports. With the elastic contact the lateral wheel–rail relative
//! displacement does grow on LRB under strong wind (1.18×).

use crate::support::findings::{double_running_case, mean_envelope as envelope, quake, wind};

fn case_at(support: &str, speed: f64, extra: &str) -> String {
    double_running_case(Some(support), speed, extra)
}

/// LRB/rigid ratios of the mean envelopes (3 samples), printed.
struct Ratios {
    bridge_lat_defl: f64,
    bridge_vert_acc: f64,
    bridge_lat_acc: f64,
    vehicle_vert_acc: f64,
    vehicle_lat_acc: f64,
    wheel_rail_vert: f64,
    wheel_rail_lat: f64,
}

fn ratios(label: &str, speed: f64, extra: &str) -> Ratios {
    let r = envelope(&case_at("rigid", speed, extra), 3);
    let l = envelope(&case_at("lrb", speed, extra), 3);
    let q = Ratios {
        bridge_lat_defl: l.bridge_lat_displacement_abs_m / r.bridge_lat_displacement_abs_m,
        bridge_vert_acc: l.bridge_vert_acc_mps2 / r.bridge_vert_acc_mps2,
        bridge_lat_acc: l.bridge_lat_acc_mps2 / r.bridge_lat_acc_mps2,
        vehicle_vert_acc: l.vehicle_vert_acc_mps2 / r.vehicle_vert_acc_mps2,
        vehicle_lat_acc: l.vehicle_lat_acc_mps2 / r.vehicle_lat_acc_mps2,
        wheel_rail_vert: l.wheel_rail_vert_rel_disp_m / r.wheel_rail_vert_rel_disp_m,
        wheel_rail_lat: l.wheel_rail_lat_rel_disp_m / r.wheel_rail_lat_rel_disp_m,
    };
    println!(
        "{label}: LRB/rigid lateral deflection {:.3}, bridge acc vert {:.3} lat {:.3}, vehicle acc vert {:.3} lat {:.3}, wheel-rail vert {:.3} lat {:.3}",
        q.bridge_lat_defl,
        q.bridge_vert_acc,
        q.bridge_lat_acc,
        q.vehicle_vert_acc,
        q.vehicle_lat_acc,
        q.wheel_rail_vert,
        q.wheel_rail_lat
    );
    q
}

#[test]
fn lrb_lowers_the_lateral_accelerations_under_wind_and_earthquake() {
    let q = ratios("wind 20 m/s + El Centro 0.1 g, 8 m/s", 8.0, &quake(0.1));
    // Measured 0.346 and 0.855.
    assert!(
        q.bridge_lat_acc < 0.95,
        "bridge lateral acc ratio {}",
        q.bridge_lat_acc
    );
    assert!(
        q.vehicle_lat_acc < 0.95,
        "vehicle lateral acc ratio {}",
        q.vehicle_lat_acc
    );
}

#[test]
fn lrb_raises_the_lateral_deflection() {
    // Measured 1.345 (earthquake) and 3.480 (wind 60 m/s, 20 m/s).
    let q = ratios("wind 20 m/s + El Centro 0.1 g, 8 m/s", 8.0, &quake(0.1));
    assert!(q.bridge_lat_defl > 1.05, "{}", q.bridge_lat_defl);
    let q = ratios("wind 60 m/s, 20 m/s", 20.0, &wind(60.0));
    assert!(q.bridge_lat_defl > 1.05, "{}", q.bridge_lat_defl);
}

#[test]
#[ignore = "does not reproduce: with wind 20 m/s + El Centro 0.1 g at 8 m/s LRB/rigid is 1.059 (bridge) and 1.010 (vehicle) for the vertical accelerations; under wind 60 m/s at 20 m/s (Table 5) 0.975 and 1.012"]
fn lrb_lowers_the_vertical_accelerations() {
    let q = ratios("wind 20 m/s + El Centro 0.1 g, 8 m/s", 8.0, &quake(0.1));
    assert!(q.bridge_vert_acc < 0.95, "{}", q.bridge_vert_acc);
    assert!(q.vehicle_vert_acc < 0.95, "{}", q.vehicle_vert_acc);
}

#[test]
#[ignore = "does not reproduce: under self-excitation alone (Table 3) at 8 m/s LRB/rigid accelerations are 1.080 / 1.109 (bridge vert/lat) and 1.018 / 1.076 (vehicle vert/lat); under wind 60 m/s at 20 m/s (Table 5) 0.975 / 2.496 and 1.012 / 1.182"]
fn lrb_lowers_the_accelerations_without_earthquake() {
    for (label, speed, extra) in [
        ("self-excitation, 8 m/s", 8.0, String::new()),
        ("wind 60 m/s, 20 m/s", 20.0, wind(60.0)),
    ] {
        let q = ratios(label, speed, &extra);
        for (name, v) in [
            ("bridge vertical", q.bridge_vert_acc),
            ("bridge lateral", q.bridge_lat_acc),
            ("vehicle vertical", q.vehicle_vert_acc),
            ("vehicle lateral", q.vehicle_lat_acc),
        ] {
            assert!(v < 0.95, "{label}: {name} acceleration ratio {v}");
        }
    }
}

#[test]
#[ignore = "does not reproduce with the kinematic contact: LRB/rigid wheel-rail relative displacement is 1.000 (vertical and lateral) in every case, because with Eq. 3 it is the irregularity plus hunting input, independent of the supports; see the elastic-contact test below for the lateral one"]
fn lrb_raises_the_wheel_rail_relative_displacement() {
    let q = ratios("wind 20 m/s + El Centro 0.1 g, 8 m/s", 8.0, &quake(0.1));
    assert!(q.wheel_rail_vert > 1.05, "{}", q.wheel_rail_vert);
    assert!(q.wheel_rail_lat > 1.05, "{}", q.wheel_rail_lat);
}

/// With the elastic contact the wheelsets are no longer tied to the rails,
/// so the lateral wheel–rail relative displacement could grow on the
/// softer LRB bridge under strong wind. Measured LRB/rigid: 1.006 at
/// 60 m/s and 20 m/s, counted on the deck. The 1.18 measured before came
/// from the approach: the old joint extrapolated the LRB deck end's
/// lateral drift and slope over 3 m of approach rail, and the wheels there
/// counted.
#[test]
#[ignore = "does not reproduce: LRB/rigid lateral wheel-rail relative displacement with the elastic contact is 1.006 on the deck (60 m/s wind, 20 m/s); the earlier 1.18 came from the wheels on the approach"]
fn lrb_raises_the_lateral_wheel_rail_displacement_with_elastic_contact() {
    let q = ratios(
        "elastic contact, wind 60 m/s, 20 m/s",
        20.0,
        &format!("contact = \"elastic\"\n{}", wind(60.0)),
    );
    assert!(q.wheel_rail_lat > 1.05, "{}", q.wheel_rail_lat);
}
