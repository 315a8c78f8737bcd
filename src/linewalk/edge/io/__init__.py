"""Files, reports and plots at the edge: matplotlib and pandas are imported only here."""
