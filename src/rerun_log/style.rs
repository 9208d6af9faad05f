//! The app's colours as RGBA bytes (unmultiplied alpha, as Rerun takes them), so that a
//! recording looks like the app without the `app` feature; a test checks them against
//! `app::render::palette` whenever both are built.

use crate::geometry::Method;

/// An RGBA colour, unmultiplied alpha.
pub type Rgba = [u8; 4];

/// The x, y, z components of the plotted rotation vectors (palette `PLOT_AXIS_COLORS`).
pub const PLOT_AXIS: [Rgba; 3] = [
    [0xef, 0x53, 0x50, 0xff],
    [0x66, 0xbb, 0x6a, 0xff],
    [0x42, 0xa5, 0xf5, 0xff],
];

/// The scaled κ̄ of eq 31, translucent under the error lines: the axis colours at half
/// alpha (palette `PLOT_KAPPA_COLORS`, which egui stores premultiplied).
pub const PLOT_KAPPA: [Rgba; 3] = [
    [0xef, 0x53, 0x50, 0x80],
    [0x66, 0xbb, 0x6a, 0x80],
    [0x42, 0xa5, 0xf5, 0x80],
];

/// θ_min (palette `PLOT_THETA`).
pub const PLOT_THETA: Rgba = [0xff, 0xb7, 0x4d, 0xff];

/// The margin π − d_min from the degenerate set (palette `PLOT_MARGIN`).
pub const PLOT_MARGIN: Rgba = [0xba, 0x68, 0xc8, 0xff];

/// The master orientation R_m (palette `Layer::Master`).
pub const MASTER: Rgba = [0xff, 0x9a, 0x30, 0xff];
/// The slave orientation R_s (palette `Layer::Slave`).
pub const SLAVE: Rgba = [0x4f, 0xc3, 0xf7, 0xff];
/// The desired slave orientation R_sd (palette `Layer::Desired`).
pub const DESIRED: Rgba = [0xae, 0xea, 0x00, 0xff];
/// γ(θ) and κ (palette `Layer::Curve`).
pub const CURVE: Rgba = [0xb3, 0x88, 0xff, 0xff];
/// γ⊥ (palette `Layer::Perpendicular`).
pub const PERPENDICULAR: Rgba = [0x1d, 0xe9, 0xb6, 0xff];
/// The ball B_π (palette `Layer::Ball`).
pub const BALL: Rgba = [0x90, 0xa4, 0xae, 0xff];
/// The robot's joints (palette `JOINT`).
pub const JOINT: Rgba = [0xcf, 0xd8, 0xdc, 0xff];

/// A method's colour: its arm in the robot view and its norms in the plots (palette
/// `method_color`).
pub fn method_color(method: Method) -> Rgba {
    match method {
        Method::Iom | Method::IomPaper => SLAVE,
        Method::Dmm => [0xf4, 0x8f, 0xb1, 0xff],
        Method::Epdm(_) => [0xff, 0xf1, 0x76, 0xff],
    }
}

#[cfg(all(test, feature = "app"))]
mod tests {
    use super::*;
    use crate::app::testing::Layer;
    use crate::geometry::EpdmAxis;
    use eframe::egui::Color32;

    fn egui(c: Rgba) -> Color32 {
        Color32::from_rgba_unmultiplied(c[0], c[1], c[2], c[3])
    }

    /// The palette module is private to the app, so its other constants are read from
    /// its source: the hex bytes of `from_rgb(..)` / `from_rgba_premultiplied(..)` after
    /// `pub const NAME` (or in `fn NAME`), in order.
    fn palette_bytes(item: &str) -> Vec<u8> {
        let src = include_str!("../app/render/palette.rs");
        let (start, end_mark) = match src.find(&format!("pub const {item}:")) {
            Some(i) => (i, ";\n"),
            None => (
                src.find(&format!("pub fn {item}("))
                    .unwrap_or_else(|| panic!("{item} not in palette.rs")),
                "\n}\n",
            ),
        };
        let rest = &src[start..];
        let end = rest.find(end_mark).unwrap();
        rest[..end]
            .split("0x")
            .skip(1)
            .map(|h| u8::from_str_radix(&h[..2], 16).unwrap())
            .collect()
    }

    fn rgb(item: &str) -> Vec<Color32> {
        palette_bytes(item)
            .chunks(3)
            .map(|c| Color32::from_rgb(c[0], c[1], c[2]))
            .collect()
    }

    #[test]
    fn colours_match_the_app_palette() {
        let axis = rgb("PLOT_AXIS_COLORS");
        assert_eq!(axis.len(), 3);
        let kappa: Vec<Color32> = palette_bytes("PLOT_KAPPA_COLORS")
            .chunks(4)
            .map(|c| Color32::from_rgba_premultiplied(c[0], c[1], c[2], c[3]))
            .collect();
        assert_eq!(kappa.len(), 3);
        for i in 0..3 {
            assert_eq!(egui(PLOT_AXIS[i]), axis[i]);
            assert_eq!(egui(PLOT_KAPPA[i]), kappa[i], "κ̄ {i}");
        }
        assert_eq!(vec![egui(PLOT_THETA)], rgb("PLOT_THETA"));
        assert_eq!(vec![egui(PLOT_MARGIN)], rgb("PLOT_MARGIN"));
        assert_eq!(vec![egui(JOINT)], rgb("JOINT"));
        assert_eq!(egui(MASTER), Layer::Master.color());
        assert_eq!(egui(SLAVE), Layer::Slave.color());
        assert_eq!(egui(DESIRED), Layer::Desired.color());
        assert_eq!(egui(CURVE), Layer::Curve.color());
        assert_eq!(egui(PERPENDICULAR), Layer::Perpendicular.color());
        assert_eq!(egui(BALL), Layer::Ball.color());
        // method_color: IOM in the slave colour, then DMM, then EPDM.
        let methods = rgb("method_color");
        assert_eq!(methods.len(), 2);
        assert_eq!(egui(method_color(Method::Iom)), Layer::Slave.color());
        assert_eq!(egui(method_color(Method::IomPaper)), Layer::Slave.color());
        assert_eq!(egui(method_color(Method::Dmm)), methods[0]);
        for a in [EpdmAxis::X, EpdmAxis::Y, EpdmAxis::Z] {
            assert_eq!(egui(method_color(Method::Epdm(a))), methods[1]);
        }
    }
}
