//! Coordinate reference systems of maps and the projections terranav
//! computes itself: UTM (transverse Mercator by the Krüger series), Web
//! Mercator, geographic on WGS-84 (see the [`super`] module doc for the
//! local frame built on them).

/// WGS-84 semi-major axis, metres.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// The coordinate reference system of a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Crs {
    /// No georeference: a PNG/JPEG (or plain TIFF) with a stated ground
    /// sampling distance. Local metres only, no lat/lon.
    Unreferenced,
    /// Geographic longitude/latitude in degrees (taken on WGS-84).
    Geographic {
        /// EPSG code, e.g. 4326.
        epsg: Option<u16>,
    },
    /// UTM on WGS-84.
    Utm {
        /// EPSG code, 32601..32660 or 32701..32760.
        epsg: u16,
        /// Zone 1..=60.
        zone: u8,
        /// Northern hemisphere (false northing 0) or southern (10 000 km).
        north: bool,
    },
    /// Web Mercator (EPSG:3857) in metres of the projection.
    WebMercator {
        /// EPSG code (3857, or the older 3785).
        epsg: u16,
    },
    /// Another projected CRS, read as metres; no lat/lon conversion.
    OtherProjected {
        /// EPSG code, if given.
        epsg: Option<u16>,
    },
}

impl Crs {
    /// The projected CRS for an EPSG code: UTM, Web Mercator or other.
    pub fn projected(epsg: Option<u16>) -> Crs {
        match epsg {
            Some(c @ 32601..=32660) => Crs::Utm {
                epsg: c,
                zone: (c - 32600) as u8,
                north: true,
            },
            Some(c @ 32701..=32760) => Crs::Utm {
                epsg: c,
                zone: (c - 32700) as u8,
                north: false,
            },
            Some(c @ (3857 | 3785)) => Crs::WebMercator { epsg: c },
            other => Crs::OtherProjected { epsg: other },
        }
    }

    /// The EPSG code, if known.
    pub fn epsg(&self) -> Option<u16> {
        match *self {
            Crs::Unreferenced => None,
            Crs::Geographic { epsg } | Crs::OtherProjected { epsg } => epsg,
            Crs::Utm { epsg, .. } | Crs::WebMercator { epsg } => Some(epsg),
        }
    }

    /// `true` for geographic (degree) CRSs.
    pub fn is_geographic(&self) -> bool {
        matches!(self, Crs::Geographic { .. })
    }

    /// `true` for projected CRSs (UTM, Web Mercator, other).
    pub fn is_projected(&self) -> bool {
        matches!(
            self,
            Crs::Utm { .. } | Crs::WebMercator { .. } | Crs::OtherProjected { .. }
        )
    }

    /// CRS coordinates (X, Y) of a WGS-84 point, or `None` when the CRS has
    /// no known projection. Geographic: (lon, lat) in degrees.
    pub fn from_lat_lon(&self, lat_deg: f64, lon_deg: f64) -> Option<(f64, f64)> {
        match *self {
            Crs::Geographic { .. } => Some((lon_deg, lat_deg)),
            Crs::Utm { zone, north, .. } => Some(utm_from_lat_lon(lat_deg, lon_deg, zone, north)),
            Crs::WebMercator { .. } => Some(web_mercator_from_lat_lon(lat_deg, lon_deg)),
            Crs::Unreferenced | Crs::OtherProjected { .. } => None,
        }
    }

    /// WGS-84 (lat, lon) in degrees of CRS coordinates (X, Y), or `None`
    /// when the CRS has no known projection.
    pub fn to_lat_lon(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        match *self {
            Crs::Geographic { .. } => Some((y, x)),
            Crs::WebMercator { .. } => {
                let lon = (x / WGS84_A_M).to_degrees();
                let lat =
                    (2.0 * (y / WGS84_A_M).exp().atan() - std::f64::consts::FRAC_PI_2).to_degrees();
                Some((lat, lon))
            }
            Crs::Utm { zone, north, .. } => {
                // Newton on the forward projection, from a spherical guess.
                let lon0 = utm_central_meridian_deg(zone);
                let n = if north { y } else { y - 10_000_000.0 };
                let mut lat = n / 110_574.0;
                let mut lon = lon0 + (x - 500_000.0) / (111_320.0 * lat.to_radians().cos());
                for _ in 0..20 {
                    let (fx, fy) = utm_from_lat_lon(lat, lon, zone, north);
                    let (rx, ry) = (fx - x, fy - y);
                    if rx.abs() < 1e-7 && ry.abs() < 1e-7 {
                        break;
                    }
                    let h = 1e-6;
                    let (ax, ay) = utm_from_lat_lon(lat + h, lon, zone, north);
                    let (bx, by) = utm_from_lat_lon(lat, lon + h, zone, north);
                    let (j11, j21) = ((ax - fx) / h, (ay - fy) / h);
                    let (j12, j22) = ((bx - fx) / h, (by - fy) / h);
                    let det = j11 * j22 - j12 * j21;
                    if det == 0.0 || !det.is_finite() {
                        return None;
                    }
                    lat -= (j22 * rx - j12 * ry) / det;
                    lon -= (-j21 * rx + j11 * ry) / det;
                }
                (lat.is_finite() && lon.is_finite()).then_some((lat, lon))
            }
            Crs::Unreferenced | Crs::OtherProjected { .. } => None,
        }
    }
}

impl std::fmt::Display for Crs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self, self.epsg()) {
            (Crs::Unreferenced, _) => write!(f, "no georeference"),
            (_, Some(c)) => write!(f, "EPSG:{c}"),
            (Crs::Geographic { .. }, None) => write!(f, "geographic (unknown EPSG)"),
            (_, None) => write!(f, "projected (unknown EPSG)"),
        }
    }
}

/// Central meridian of a UTM zone, degrees.
pub fn utm_central_meridian_deg(zone: u8) -> f64 {
    -183.0 + 6.0 * f64::from(zone)
}

/// UTM (easting, northing) in metres of a WGS-84 point in a given zone
/// (not necessarily the point's own zone): transverse Mercator with
/// k₀ = 0.9996, false easting 500 km, false northing 0 (north) or 10 000 km
/// (south).
pub fn utm_from_lat_lon(lat_deg: f64, lon_deg: f64, zone: u8, north: bool) -> (f64, f64) {
    let (x, y) = transverse_mercator(lat_deg, lon_deg, utm_central_meridian_deg(zone), 0.9996);
    (500_000.0 + x, if north { y } else { y + 10_000_000.0 })
}

/// Transverse Mercator on WGS-84 by the Krüger series (to n⁴; Karney 2011,
/// "Transverse Mercator with an accuracy of a few nanometers", eq. 7–11,
/// truncated): (x east, y north) in metres from the central meridian
/// `lon0_deg` and the equator, scaled by `k0`.
pub fn transverse_mercator(lat_deg: f64, lon_deg: f64, lon0_deg: f64, k0: f64) -> (f64, f64) {
    let n = WGS84_F / (2.0 - WGS84_F);
    let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
    let a_rect = WGS84_A_M / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0);
    let alpha = [
        n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0,
        13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0,
        61.0 * n3 / 240.0 - 103.0 * n4 / 140.0,
        49561.0 * n4 / 161_280.0,
    ];
    let phi = lat_deg.to_radians();
    let lam = (lon_deg - lon0_deg).to_radians();
    let e = (WGS84_F * (2.0 - WGS84_F)).sqrt();
    // Conformal latitude, as t = tan χ.
    let t = (phi.sin().atanh() - e * (e * phi.sin()).atanh()).sinh();
    let xi_p = t.atan2(lam.cos());
    let eta_p = (lam.sin() / (1.0 + t * t).sqrt()).atanh();
    let mut xi = xi_p;
    let mut eta = eta_p;
    for (j, a) in alpha.iter().enumerate() {
        let k = 2.0 * (j as f64 + 1.0);
        xi += a * (k * xi_p).sin() * (k * eta_p).cosh();
        eta += a * (k * xi_p).cos() * (k * eta_p).sinh();
    }
    (k0 * a_rect * eta, k0 * a_rect * xi)
}

/// Web Mercator (EPSG:3857) (x, y) in metres of a WGS-84 point: the spherical
/// Mercator formulas with R = 6 378 137 m applied to geodetic lat/lon.
pub fn web_mercator_from_lat_lon(lat_deg: f64, lon_deg: f64) -> (f64, f64) {
    let x = WGS84_A_M * lon_deg.to_radians();
    let y = WGS84_A_M
        * (std::f64::consts::FRAC_PI_4 + lat_deg.to_radians() / 2.0)
            .tan()
            .ln();
    (x, y)
}

/// WGS-84 radii of curvature at a latitude: (meridian M, prime vertical N),
/// metres.
pub fn wgs84_radii_m(lat_deg: f64) -> (f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let s = lat_deg.to_radians().sin();
    let w = 1.0 - e2 * s * s;
    (
        WGS84_A_M * (1.0 - e2) / (w * w.sqrt()),
        WGS84_A_M / w.sqrt(),
    )
}

/// CRS units per ground metre (east, north) and the direction of true north
/// (degrees clockwise from grid north) at a point, by central differences of
/// the forward projection over ±10 m of ground.
pub(super) fn local_scale(crs: &Crs, lat_deg: f64, lon_deg: f64) -> ((f64, f64), f64) {
    let (m, n) = wgs84_radii_m(lat_deg);
    let d = 10.0;
    let dlat = (d / m).to_degrees();
    let dlon = (d / (n * lat_deg.to_radians().cos())).to_degrees();
    let p = |lat: f64, lon: f64| crs.from_lat_lon(lat, lon).unwrap_or((0.0, 0.0));
    let (ex1, ey1) = p(lat_deg, lon_deg + dlon);
    let (ex0, ey0) = p(lat_deg, lon_deg - dlon);
    let (nx1, ny1) = p(lat_deg + dlat, lon_deg);
    let (nx0, ny0) = p(lat_deg - dlat, lon_deg);
    let kx = (ex1 - ex0).hypot(ey1 - ey0) / (2.0 * d);
    let ky = (nx1 - nx0).hypot(ny1 - ny0) / (2.0 * d);
    let north = (nx1 - nx0).atan2(ny1 - ny0).to_degrees();
    ((kx, ky), north)
}
