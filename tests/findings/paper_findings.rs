//! The paper's first findings (§4, §6) on the default bridge: the vertical
//! response is governed by the moving load and the self-excitation, wind
//! mainly raises the lateral response, and the lateral response grows with
//! the mean wind speed and with the PGA.

use crate::support::findings::{double_running_case, mean_envelope, quake, wind};
use vbcv::response::Envelope;

/// The default-support case at 8 m/s.
fn case(extra: &str) -> String {
    double_running_case(None, 8.0, extra)
}

/// Mean envelope over three samples.
fn envelope(toml: &str) -> Envelope {
    mean_envelope(toml, 3)
}

#[test]
fn vertical_response_is_governed_by_the_moving_load_and_self_excitation() {
    let smooth = {
        let t = case("").replace(
            "[case.track]\n        irregularity = \"china-60kg-seamless\"",
            "[case.hunting]\n        enabled = false",
        );
        envelope(&t)
    };
    let self_exc = envelope(&case(""));
    let windy = envelope(&case(&wind(40.0)));
    println!(
        "vertical deflection: smooth {:.4e}, self-excited {:.4e}, + wind 40 m/s {:.4e}",
        smooth.bridge_vert_deflection_m,
        self_exc.bridge_vert_deflection_m,
        windy.bridge_vert_deflection_m
    );
    // The moving load alone gives almost all of the vertical deflection …
    assert!(smooth.bridge_vert_deflection_m > 0.8 * self_exc.bridge_vert_deflection_m);
    // … and wind changes it by little.
    assert!(
        (windy.bridge_vert_deflection_m / self_exc.bridge_vert_deflection_m - 1.0).abs() < 0.15
    );
    // The self-excitation is what drives the vehicle's vertical vibration.
    assert!(
        self_exc.vehicle_vert_acc_mps2 > 1.5 * smooth.vehicle_vert_acc_mps2,
        "{} vs {}",
        self_exc.vehicle_vert_acc_mps2,
        smooth.vehicle_vert_acc_mps2
    );
}

#[test]
fn wind_mainly_raises_the_lateral_response() {
    let calm = envelope(&case(""));
    let windy = envelope(&case(&wind(40.0)));
    let lat = windy.bridge_lat_acc_mps2 / calm.bridge_lat_acc_mps2;
    let ver = windy.bridge_vert_acc_mps2 / calm.bridge_vert_acc_mps2;
    let veh = windy.vehicle_lat_acc_mps2 / calm.vehicle_lat_acc_mps2;
    println!(
        "wind 40 m/s / calm: bridge lateral acc × {lat:.2}, vertical × {ver:.2}, vehicle lateral × {veh:.2}"
    );
    assert!(lat > 2.0 && veh > 2.0);
    assert!(lat > 1.5 * ver);
}

#[test]
fn lateral_response_grows_with_mean_wind_and_with_pga() {
    let by_wind: Vec<Envelope> = [20.0, 40.0, 60.0]
        .iter()
        .map(|&u| envelope(&case(&wind(u))))
        .collect();
    let by_pga: Vec<Envelope> = [0.05, 0.15, 0.3]
        .iter()
        .map(|&a| envelope(&case(&quake(a))))
        .collect();
    let lw: Vec<f64> = by_wind.iter().map(|e| e.bridge_lat_acc_mps2).collect();
    let lp: Vec<f64> = by_pga.iter().map(|e| e.bridge_lat_acc_mps2).collect();
    let vw: Vec<f64> = by_wind.iter().map(|e| e.vehicle_lat_acc_mps2).collect();
    println!(
        "bridge lateral acc vs wind {lw:?}, vs PGA {lp:?}; vehicle lateral acc vs wind {vw:?}"
    );
    assert!(lw.windows(2).all(|w| w[1] > w[0]));
    assert!(lp.windows(2).all(|w| w[1] > w[0]));
    assert!(vw.windows(2).all(|w| w[1] > w[0]));
    // The paper: the response is more sensitive to the earthquake than to
    // the operational wind.
    assert!(lp[2] > lw[0] * 2.0);
}
