set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'baffle-height-energy-7da63c86136c.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 7da63c86136c: energies'
plot 'baffle-height-energy-7da63c86136c.dat' using 1:2 with lines title 'E_K', 'baffle-height-energy-7da63c86136c.dat' using 1:3 with lines title 'E_P', 'baffle-height-energy-7da63c86136c.dat' using 1:4 with lines title 'E_D'
set output 'baffle-height-flow-7da63c86136c.png'
set ylabel 'flow rate (m3/s)'
set title 'case 7da63c86136c: flow rate at each plane'
plot 'baffle-height-flow-7da63c86136c.dat' index 0 using 1:2 with lines title 'p1', 'baffle-height-flow-7da63c86136c.dat' index 1 using 1:2 with lines title 'p2'
