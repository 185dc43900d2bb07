//! A parser for ROS 2 `.msg` / `.srv` interface text, enough to list fields
//! (name and long type name, in order). Constants and default values are
//! skipped; it does not validate the full IDL.

use super::schema::Field;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum MsgDefError {
    #[error("line {line}: expected `TYPE NAME`, got {text:?}")]
    BadField { line: usize, text: String },
    #[error("a .srv needs exactly one `---` separator, found {found}")]
    BadService { found: usize },
}

/// The ROS primitive type names (long form equals short form).
const PRIMITIVES: [&str; 17] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring", "float", "double",
];

/// Parses `.msg` text of package `package` into its fields.
pub fn parse_msg(package: &str, text: &str) -> Result<Vec<Field>, MsgDefError> {
    let mut fields = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name)) = (words.next(), words.next()) else {
            return Err(MsgDefError::BadField { line: index + 1, text: raw.to_string() });
        };
        // `TYPE NAME=VALUE` is a constant, not a field.
        if name.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
            continue;
        }
        fields.push(Field { name: leak(name), ros_type: long_type(package, ty) });
    }
    Ok(fields)
}

/// Parses `.srv` text into (request fields, response fields).
pub fn parse_srv(package: &str, text: &str) -> Result<(Vec<Field>, Vec<Field>), MsgDefError> {
    let parts: Vec<&str> = split_srv(text);
    if parts.len() != 2 {
        return Err(MsgDefError::BadService { found: parts.len().saturating_sub(1) });
    }
    Ok((parse_msg(package, parts[0])?, parse_msg(package, parts[1])?))
}

fn split_srv(text: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let mut start = 0;
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if line.trim() == "---" {
            parts.push(&text[start..offset]);
            start = offset + line.len();
        }
        offset += line.len();
    }
    parts.push(&text[start..]);
    parts
}

/// Field names in parsed tables are few and static in practice; leaking keeps
/// [`Field`] `'static` for both the generated and the parsed tables.
fn leak(name: &str) -> &'static str {
    Box::leak(name.to_string().into_boxed_str())
}

/// `Header` -> `std_msgs/msg/Header`, `pkg/T` -> `pkg/msg/T`, `T` -> `package/msg/T`,
/// keeping array suffixes; bounded strings (`string<=N`) keep their bound.
pub fn long_type(package: &str, ty: &str) -> String {
    let (base, suffix) = match ty.find('[') {
        Some(i) => (&ty[..i], &ty[i..]),
        None => (ty, ""),
    };
    let base_name = base.split("<=").next().unwrap_or(base);
    let long = if PRIMITIVES.contains(&base_name) {
        base.to_string()
    } else if base == "Header" {
        "std_msgs/msg/Header".to_string()
    } else {
        let parts: Vec<&str> = base.split('/').collect();
        match parts.as_slice() {
            [name] => format!("{package}/msg/{name}"),
            [pkg, name] => format!("{pkg}/msg/{name}"),
            _ => base.to_string(),
        }
    };
    format!("{long}{suffix}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_skipping_comments_constants_and_defaults() {
        let text = "# c\nuint8 FOO=3\nstring BAR = \"x\"\nHeader header # stamp\nint32 x 5\nMatch[] m\nstd_msgs/String s\nuint8[4] fixed\n";
        let fields = parse_msg("p", text).unwrap();
        let got: Vec<(&str, &str)> = fields.iter().map(|f| (f.name, f.ros_type.as_str())).collect();
        assert_eq!(
            got,
            [
                ("header", "std_msgs/msg/Header"),
                ("x", "int32"),
                ("m", "p/msg/Match[]"),
                ("s", "std_msgs/msg/String"),
                ("fixed", "uint8[4]"),
            ]
        );
    }

    #[test]
    fn service_needs_one_separator() {
        let (req, res) = parse_srv("p", "string a\n---\nbool ok\n").unwrap();
        assert_eq!((req.len(), res.len()), (1, 1));
        assert_eq!(parse_srv("p", "string a\n"), Err(MsgDefError::BadService { found: 0 }));
        assert!(matches!(parse_msg("p", "lonely\n"), Err(MsgDefError::BadField { line: 1, .. })));
    }
}
