//! The names of array elements in an FMI 2.0 description, which has scalars only: element
//! (i, j) of `alpha` is `alpha[i,j]`, 1-based, the form of FMI 2.0's structured convention
//! (§2.2.9). Every element name is written and read here, so that the FMI 3.0 rendering (one
//! array variable with `<Dimension>`) can map one onto the other.

/// The name of element `indices` (1-based) of array `base`: `u[2]`, `alpha[1,2]`; `base` itself
/// for a scalar (no indices).
pub fn element_name(base: &str, indices: &[usize]) -> String {
    if indices.is_empty() {
        return base.to_string();
    }
    let list: Vec<String> = indices.iter().map(usize::to_string).collect();
    format!("{base}[{}]", list.join(","))
}

/// The array and 1-based indices of an element's name (`"alpha[1,2]"` → `("alpha", [1, 2])`);
/// a name without a well-formed index list is a scalar: `(name, [])`.
pub fn parse_element(name: &str) -> (&str, Vec<usize>) {
    let scalar = (name, Vec::new());
    let Some((base, rest)) = name.split_once('[') else {
        return scalar;
    };
    let Some(list) = rest.strip_suffix(']') else {
        return scalar;
    };
    let indices: Option<Vec<usize>> = list
        .split(',')
        .map(|s| {
            s.parse::<usize>()
                .ok()
                .filter(|&i| i >= 1 && s == i.to_string())
        })
        .collect();
    match indices {
        Some(ix) if !base.is_empty() => (base, ix),
        _ => scalar,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for (base, ix) in [("u", vec![2]), ("alpha", vec![1, 2]), ("mode", vec![])] {
            let n = element_name(base, &ix);
            assert_eq!(parse_element(&n), (base, ix));
        }
        assert_eq!(element_name("alpha", &[1, 2]), "alpha[1,2]");
        for odd in [
            "u[", "u[]", "u[0]", "u[01]", "[1]", "u[1]x", "u[a]", "u[1,]",
        ] {
            assert_eq!(parse_element(odd), (odd, vec![]), "{odd}");
        }
    }
}
