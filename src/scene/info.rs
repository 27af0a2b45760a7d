use super::Scene; pub fn describe(s: &Scene) -> String { format!("{}\n", s.name) }
