//! Small dense linear algebra over fixed storage with runtime sizes, for [`super`]: LU with
//! partial pivoting, Householder least squares, Cholesky, cyclic Jacobi (symmetric
//! eigenvalues) and the EISPACK `balanc` / `elmhes` / `hqr` eigenvalue chain.
//!
//! Every routine works on the leading `n × n` (or `rows × cols`) block of a fixed buffer, so
//! one code path serves every size up to the buffer's capacity; none allocates or panics (all
//! indices stay below the runtime sizes, which the callers check against the capacities).

// Index loops mirror the matrices' subscripts.
#![allow(clippy::needless_range_loop)]

/// A singular pivot (or one that is not finite) met by [`lu_factor`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Singular;

/// `P A = L U` in place (unit lower `L` below the diagonal, `U` on and above it) with partial
/// pivoting; `piv[i]` is the row swapped into row `i`. Returns `ln |det A|` and the
/// determinant's sign, or [`Singular`] when a pivot is zero or not finite.
pub(crate) fn lu_factor<const C: usize>(
    a: &mut [[f64; C]; C],
    n: usize,
    piv: &mut [usize; C],
) -> Result<(f64, f64), Singular> {
    let mut log_det = 0.0;
    let mut sign = 1.0;
    for k in 0..n {
        let mut p = k;
        let mut best = libm::fabs(a[k][k]);
        for i in k + 1..n {
            let v = libm::fabs(a[i][k]);
            if v > best {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if best == 0.0 || !best.is_finite() {
            return Err(Singular);
        }
        if p != k {
            a.swap(p, k);
            sign = -sign;
        }
        let pivot = a[k][k];
        if pivot < 0.0 {
            sign = -sign;
        }
        log_det += libm::log(best);
        let inv = 1.0 / pivot;
        for i in k + 1..n {
            let f = a[i][k] * inv;
            a[i][k] = f;
            if f != 0.0 {
                for j in k + 1..n {
                    a[i][j] -= f * a[k][j];
                }
            }
        }
    }
    Ok((log_det, sign))
}

/// Solve `A x = b` in place with the factors of [`lu_factor`].
pub(crate) fn lu_solve<const C: usize>(
    lu: &[[f64; C]; C],
    n: usize,
    piv: &[usize; C],
    b: &mut [f64; C],
) {
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for i in 0..n {
        let mut s = b[i];
        for j in 0..i {
            s -= lu[i][j] * b[j];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for j in i + 1..n {
            s -= lu[i][j] * b[j];
        }
        b[i] = s / lu[i][i];
    }
}

/// `A⁻¹` from the factors of [`lu_factor`].
pub(crate) fn lu_inverse<const C: usize>(
    lu: &[[f64; C]; C],
    n: usize,
    piv: &[usize; C],
    out: &mut [[f64; C]; C],
) {
    let mut col = [0.0; C];
    for j in 0..n {
        col[..n].fill(0.0);
        col[j] = 1.0;
        lu_solve(lu, n, piv, &mut col);
        for i in 0..n {
            out[i][j] = col[i];
        }
    }
}

/// The least-squares solution `X` (`cols × k`) of `M X = N` for `M` of `rows × cols`
/// (`rows ≥ cols`) by Householder QR, `M` and `N` overwritten; `X` in the first `cols` rows of
/// `N`. Returns the smallest `|R_jj|` relative to the largest (0 for a rank-deficient `M`).
pub(crate) fn least_squares<const RC: usize, const CC: usize>(
    m: &mut [[f64; CC]; RC],
    rows: usize,
    cols: usize,
    rhs: &mut [[f64; CC]; RC],
    k: usize,
) -> f64 {
    let mut rdiag = [0.0; CC];
    for j in 0..cols {
        let mut norm = 0.0;
        for i in j..rows {
            norm += m[i][j] * m[i][j];
        }
        let norm = libm::sqrt(norm);
        if norm == 0.0 || !norm.is_finite() {
            return 0.0;
        }
        let alpha = if m[j][j] > 0.0 { -norm } else { norm };
        // v = x − α e₁, stored in column j from row j; H = I − 2 v vᵀ / (vᵀv).
        m[j][j] -= alpha;
        let mut vtv = 0.0;
        for i in j..rows {
            vtv += m[i][j] * m[i][j];
        }
        for c in j + 1..cols {
            let mut d = 0.0;
            for i in j..rows {
                d += m[i][j] * m[i][c];
            }
            let f = 2.0 * d / vtv;
            for i in j..rows {
                m[i][c] -= f * m[i][j];
            }
        }
        for c in 0..k {
            let mut d = 0.0;
            for i in j..rows {
                d += m[i][j] * rhs[i][c];
            }
            let f = 2.0 * d / vtv;
            for i in j..rows {
                rhs[i][c] -= f * m[i][j];
            }
        }
        rdiag[j] = alpha;
    }
    let mut big = 0.0_f64;
    let mut small = f64::INFINITY;
    for &d in &rdiag[..cols] {
        big = big.max(libm::fabs(d));
        small = small.min(libm::fabs(d));
    }
    for c in 0..k {
        for i in (0..cols).rev() {
            let mut s = rhs[i][c];
            for j in i + 1..cols {
                s -= m[i][j] * rhs[j][c];
            }
            rhs[i][c] = s / rdiag[i];
        }
    }
    if big > 0.0 { small / big } else { 0.0 }
}

/// The lower Cholesky factor `L` (`A = L Lᵀ`) of the symmetric `n × n` block, in place (the
/// upper triangle is left as is); `Err(i)` names the first non-positive pivot.
pub(crate) fn cholesky<const C: usize>(a: &mut [[f64; C]; C], n: usize) -> Result<(), usize> {
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d <= 0.0 || !d.is_finite() {
            return Err(j);
        }
        let l = libm::sqrt(d);
        a[j][j] = l;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / l;
        }
    }
    Ok(())
}

/// Solve `L Lᵀ x = b` in place with the factor of [`cholesky`].
pub(crate) fn cholesky_solve<const C: usize>(l: &[[f64; C]; C], n: usize, b: &mut [f64; C]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

/// The eigenvalues of the symmetric `n × n` block by cyclic Jacobi rotations (the block is
/// destroyed), into `out[..n]`, unsorted. Stops when the off-diagonal part is below
/// `ε²`-relative of the whole, or after 64 sweeps (Jacobi converges quadratically; 10 sweeps
/// are plenty for `n ≤ 8`).
pub(crate) fn symmetric_eigenvalues<const C: usize>(
    a: &mut [[f64; C]; C],
    n: usize,
    out: &mut [f64; C],
) {
    for _ in 0..64 {
        let mut off = 0.0;
        let mut total = 0.0;
        for i in 0..n {
            for j in 0..n {
                let v = a[i][j] * a[i][j];
                total += v;
                if i != j {
                    off += v;
                }
            }
        }
        if off <= total * (f64::EPSILON * f64::EPSILON) || !off.is_finite() {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = if theta >= 0.0 {
                    1.0 / (theta + libm::sqrt(theta * theta + 1.0))
                } else {
                    -1.0 / (-theta + libm::sqrt(theta * theta + 1.0))
                };
                let c = 1.0 / libm::sqrt(t * t + 1.0);
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                a[p][q] = 0.0;
                a[q][p] = 0.0;
            }
        }
    }
    for i in 0..n {
        out[i] = a[i][i];
    }
}

/// Capacity of the eigenvalue routines (`n ≤ 8`), with one-based indexing (row and column 0
/// unused), as in EISPACK.
pub(crate) const EIG_CAP: usize = 9;

/// The eigenvalues `(re, im)` of the `n × n` block of `a` (`n ≤ 8`, zero-based input) into
/// `out[..n]`, unsorted: balancing (EISPACK `balanc`), reduction to upper Hessenberg form by
/// stabilized elementary similarity transforms (`elmhes`), and the Francis double-shift QR
/// iteration (`hqr`), as in Numerical Recipes §11.5-11.6. `Err(())` if an eigenvalue takes
/// more than 60 iterations (never seen for finite input).
pub(crate) fn eigenvalues(
    a: &[[f64; 8]; 8],
    n: usize,
    out: &mut [(f64, f64); 8],
) -> Result<(), ()> {
    let mut h = [[0.0; EIG_CAP]; EIG_CAP];
    for i in 0..n {
        for j in 0..n {
            h[i + 1][j + 1] = a[i][j];
        }
    }
    balance(&mut h, n);
    hessenberg(&mut h, n);
    let mut wr = [0.0; EIG_CAP];
    let mut wi = [0.0; EIG_CAP];
    hqr(&mut h, n, &mut wr, &mut wi)?;
    for i in 0..n {
        out[i] = (wr[i + 1], wi[i + 1]);
    }
    Ok(())
}

/// EISPACK `balanc` (power-of-2 row/column scaling, no permutations), one-based.
fn balance(a: &mut [[f64; EIG_CAP]; EIG_CAP], n: usize) {
    const RADIX: f64 = 2.0;
    const SQRDX: f64 = RADIX * RADIX;
    let mut done = false;
    let mut sweeps = 0;
    while !done && sweeps < 100 {
        done = true;
        sweeps += 1;
        for i in 1..=n {
            let mut r = 0.0;
            let mut c = 0.0;
            for j in 1..=n {
                if j != i {
                    c += libm::fabs(a[j][i]);
                    r += libm::fabs(a[i][j]);
                }
            }
            if c != 0.0 && r != 0.0 && c.is_finite() && r.is_finite() {
                let mut g = r / RADIX;
                let mut f = 1.0;
                let s = c + r;
                while c < g {
                    f *= RADIX;
                    c *= SQRDX;
                }
                g = r * RADIX;
                while c > g {
                    f /= RADIX;
                    c /= SQRDX;
                }
                if (c + r) / f < 0.95 * s {
                    done = false;
                    let g = 1.0 / f;
                    for j in 1..=n {
                        a[i][j] *= g;
                    }
                    for j in 1..=n {
                        a[j][i] *= f;
                    }
                }
            }
        }
    }
}

/// EISPACK `elmhes`, one-based; the multipliers below the subdiagonal are zeroed afterwards.
fn hessenberg(a: &mut [[f64; EIG_CAP]; EIG_CAP], n: usize) {
    for m in 2..n {
        let mut x = 0.0;
        let mut i = m;
        for j in m..=n {
            if libm::fabs(a[j][m - 1]) > libm::fabs(x) {
                x = a[j][m - 1];
                i = j;
            }
        }
        if i != m {
            for j in m - 1..=n {
                let t = a[i][j];
                a[i][j] = a[m][j];
                a[m][j] = t;
            }
            for j in 1..=n {
                a[j].swap(i, m);
            }
        }
        if x != 0.0 {
            for i in m + 1..=n {
                let mut y = a[i][m - 1];
                if y != 0.0 {
                    y /= x;
                    a[i][m - 1] = y;
                    for j in m..=n {
                        a[i][j] -= y * a[m][j];
                    }
                    for j in 1..=n {
                        a[j][m] += y * a[j][i];
                    }
                }
            }
        }
    }
    for i in 3..=n {
        for j in 1..i - 1 {
            a[i][j] = 0.0;
        }
    }
}

fn sign(a: f64, b: f64) -> f64 {
    if b >= 0.0 {
        libm::fabs(a)
    } else {
        -libm::fabs(a)
    }
}

/// EISPACK `hqr` on an upper Hessenberg matrix, one-based, as in Numerical Recipes §11.6
/// (exceptional shifts at iterations 10 and 20; a 60-iteration limit per eigenvalue).
#[allow(clippy::many_single_char_names)]
fn hqr(
    a: &mut [[f64; EIG_CAP]; EIG_CAP],
    n: usize,
    wr: &mut [f64; EIG_CAP],
    wi: &mut [f64; EIG_CAP],
) -> Result<(), ()> {
    let n = n as isize;
    let mut anorm = 0.0;
    for i in 1..=n {
        for j in (i - 1).max(1)..=n {
            anorm += libm::fabs(a[i as usize][j as usize]);
        }
    }
    let mut nn: isize = n;
    let mut t = 0.0;
    // a[i][j] with isize indices (all callers keep 1 ≤ i, j ≤ n).
    macro_rules! at {
        ($i:expr, $j:expr) => {
            a[($i) as usize][($j) as usize]
        };
    }
    while nn >= 1 {
        let mut its = 0;
        let mut l: isize;
        loop {
            l = nn;
            while l >= 2 {
                let mut s = libm::fabs(at!(l - 1, l - 1)) + libm::fabs(at!(l, l));
                if s == 0.0 {
                    s = anorm;
                }
                if libm::fabs(at!(l, l - 1)) + s == s {
                    at!(l, l - 1) = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = at!(nn, nn);
            if l == nn {
                wr[nn as usize] = x + t;
                wi[nn as usize] = 0.0;
                nn -= 1;
            } else {
                let mut y = at!(nn - 1, nn - 1);
                let mut w = at!(nn, nn - 1) * at!(nn - 1, nn);
                if l == nn - 1 {
                    let p = 0.5 * (y - x);
                    let q = p * p + w;
                    let mut z = libm::sqrt(libm::fabs(q));
                    x += t;
                    if q >= 0.0 {
                        z = p + sign(z, p);
                        wr[(nn - 1) as usize] = x + z;
                        wr[nn as usize] = x + z;
                        if z != 0.0 {
                            wr[nn as usize] = x - w / z;
                        }
                        wi[(nn - 1) as usize] = 0.0;
                        wi[nn as usize] = 0.0;
                    } else {
                        wr[(nn - 1) as usize] = x + p;
                        wr[nn as usize] = x + p;
                        wi[(nn - 1) as usize] = -z;
                        wi[nn as usize] = z;
                    }
                    nn -= 2;
                } else {
                    if its == 60 {
                        return Err(());
                    }
                    if its == 10 || its == 20 {
                        t += x;
                        for i in 1..=nn {
                            at!(i, i) -= x;
                        }
                        let s = libm::fabs(at!(nn, nn - 1)) + libm::fabs(at!(nn - 1, nn - 2));
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    let mut m = nn - 2;
                    let (mut p, mut q, mut r);
                    let mut z;
                    loop {
                        z = at!(m, m);
                        r = x - z;
                        let s = y - z;
                        p = (r * s - w) / at!(m + 1, m) + at!(m, m + 1);
                        q = at!(m + 1, m + 1) - z - r - s;
                        r = at!(m + 2, m + 1);
                        let s = libm::fabs(p) + libm::fabs(q) + libm::fabs(r);
                        p /= s;
                        q /= s;
                        r /= s;
                        if m == l {
                            break;
                        }
                        let u = libm::fabs(at!(m, m - 1)) * (libm::fabs(q) + libm::fabs(r));
                        let v = libm::fabs(p)
                            * (libm::fabs(at!(m - 1, m - 1))
                                + libm::fabs(z)
                                + libm::fabs(at!(m + 1, m + 1)));
                        if u + v == v {
                            break;
                        }
                        m -= 1;
                    }
                    for i in m + 2..=nn {
                        at!(i, i - 2) = 0.0;
                        if i != m + 2 {
                            at!(i, i - 3) = 0.0;
                        }
                    }
                    let mut k = m;
                    while k < nn {
                        if k != m {
                            p = at!(k, k - 1);
                            q = at!(k + 1, k - 1);
                            r = 0.0;
                            if k != nn - 1 {
                                r = at!(k + 2, k - 1);
                            }
                            x = libm::fabs(p) + libm::fabs(q) + libm::fabs(r);
                            if x != 0.0 {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        let s = sign(libm::sqrt(p * p + q * q + r * r), p);
                        if s != 0.0 {
                            if k == m {
                                if l != m {
                                    at!(k, k - 1) = -at!(k, k - 1);
                                }
                            } else {
                                at!(k, k - 1) = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            z = r / s;
                            q /= p;
                            r /= p;
                            for j in k..=nn {
                                p = at!(k, j) + q * at!(k + 1, j);
                                if k != nn - 1 {
                                    p += r * at!(k + 2, j);
                                    at!(k + 2, j) -= p * z;
                                }
                                at!(k + 1, j) -= p * y;
                                at!(k, j) -= p * x;
                            }
                            let mmin = if nn < k + 3 { nn } else { k + 3 };
                            for i in l..=mmin {
                                p = x * at!(i, k) + y * at!(i, k + 1);
                                if k != nn - 1 {
                                    p += z * at!(i, k + 2);
                                    at!(i, k + 2) -= p * r;
                                }
                                at!(i, k + 1) -= p * q;
                                at!(i, k) -= p;
                            }
                        }
                        k += 1;
                    }
                }
            }
            if l >= nn - 1 {
                break;
            }
        }
    }
    Ok(())
}
