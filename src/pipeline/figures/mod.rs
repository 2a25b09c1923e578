//! One file per figure of the paper: its parameters, its compute step (which packings, which
//! measurements, which table) and its plot step.

pub mod fig02;
pub mod fig03;
pub mod fig04;
pub mod fig05;
pub mod fig06;
pub mod fig07;
pub mod fig08;
pub mod fig09;
pub mod fig10;
pub mod fig11;
pub mod fig12;
pub mod fig13;
pub mod fig14;
pub mod gallery;
pub mod scatter;
pub mod style;
