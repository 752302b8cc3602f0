set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'baffle-height-trend.png'
set xlabel 'baffles.height (m)'
set ylabel 'run-out (m), mean and range of 2 replicas'
set title 'baffle-height: runout_m against baffles.height'
plot 'baffle-height-trend.dat' index 0 using 1:2:8:9 with yerrorlines title 'material.friction_angle=27.5'
set output 'baffle-height-force.png'
set ylabel 'peak force on one baffle or dam (N), mean and range of 2 replicas'
set title 'baffle-height: peak force on one structure and the Eq. 34 band'
plot 'baffle-height-trend.dat' index 0 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (material.friction_angle=27.5)', 'baffle-height-trend.dat' index 0 using 1:3:10:11 with yerrorlines title 'peak force (material.friction_angle=27.5)'
set output 'baffle-height-volume.png'
set ylabel 'volume past the plane at the end (m3), mean and range of 2 replicas'
set title 'baffle-height: volume past each flow plane'
plot 'baffle-height-trend.dat' index 0 using 1:6:12:13 with yerrorlines title 'past p1 (material.friction_angle=27.5)', 'baffle-height-trend.dat' index 0 using 1:7:14:15 with yerrorlines title 'past p2 (material.friction_angle=27.5)'
