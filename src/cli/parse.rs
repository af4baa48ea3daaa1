//! Flag values clap cannot parse by itself, and the older spelling of
//! `--range` rewritten before clap sees it.

/// `--source`/`--sink WxH`: two positive sizes.
pub fn parse_shape(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("expected WxH, got \"{s}\""))?;
    let p = |v: &str| {
        v.parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("expected WxH with positive sizes, got \"{s}\""))
    };
    Ok((p(w)?, p(h)?))
}

/// `--range LO,HI`: two finite numbers, LO below HI.
pub fn parse_range(s: &str) -> Result<(f32, f32), String> {
    let bad = || format!("expected LO,HI with LO < HI, e.g. 0,1 or -1,1; got \"{s}\"");
    let (lo, hi) = s.split_once(',').ok_or_else(bad)?;
    let num = |v: &str| v.trim().parse::<f32>().ok().filter(|x| x.is_finite());
    match (num(lo), num(hi)) {
        (Some(lo), Some(hi)) if lo < hi => Ok((lo, hi)),
        _ => Err(bad()),
    }
}

/// `render density ... --range LO HI` (two numbers, the older form) as
/// `--range LO,HI`, the one value clap parses.
pub fn join_range_pair(args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let word = |i: usize| args.get(i).and_then(|a| a.to_str());
    if word(1) != Some("render") || word(2) != Some("density") {
        return args;
    }
    let number = |a: Option<&str>| a.is_some_and(|s| !s.contains(',') && s.parse::<f32>().is_ok());
    let mut out = Vec::with_capacity(args.len());
    let mut i = 0;
    while i < args.len() {
        if word(i) == Some("--") {
            out.extend_from_slice(&args[i..]);
            break;
        }
        if word(i) == Some("--range") && number(word(i + 1)) && number(word(i + 2)) {
            out.push(args[i].clone());
            let (lo, hi) = (word(i + 1).unwrap_or(""), word(i + 2).unwrap_or(""));
            out.push(format!("{lo},{hi}").into());
            i += 3;
            continue;
        }
        out.push(args[i].clone());
        i += 1;
    }
    out
}
